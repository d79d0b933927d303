"""A study file that fits the paper's readings to its tables: `[search]` with `use = "fit"`.

    title = "The paper's readings fitted to Table 5"
    description = "..."                   # optional
    [search]
    use = "fit"
    tables = [5]                          # any of 3, 5, 7
    sampler = "grid"                      # the readings are a small discrete grid: every
                                          # combination is run (the only sampler of a fit)
    seeds = 3                             # fit seeds: a count (the seeds after the largest
                                          # held-out seed) or a list
    heldout_seeds = 20                    # the seeds the closest combinations are confirmed
                                          # on: a count (0..n-1, the paper report's) or a list
    [search.space.table5]                 # optional, per table: reading = [values]
    position = ["dead_reckoned", "measured"]
    windows = ["whole", "steady"]         # the comparison windows scored (default: all)

The cells are the paper's (Tables 3, 5 and 7 name them), so the file has no [[scenario]] or
[[controller]]. Every error is one line naming the key, the value and what is allowed.
"""

from __future__ import annotations

import re
import tempfile
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from workbench.study.assumptions import study_assumptions
from workbench.study.fit import FitError, FitRequest, check_table, fit_space
from workbench.study.fit_run import FitRun, run_passes
from workbench.study.outdir import Owner
from workbench.study.settings import RunSettings, run_settings
from workbench.study.studyfile import MAX_SEEDS, StudyError, parse_seeds, read_study_toml

USE = "fit"
TOP = ("title", "description", "search")
KEYS = {
    "use": 'what the search asks: "fit" here (tune and stress: docs/search.md)',
    "tables": "the paper's tables fitted: a list of 3, 5, 7",
    "sampler": '"grid" (every combination of the readings is run)',
    "seeds": "the fit seeds: a count (after the largest held-out seed) or a list",
    "heldout_seeds": "the confirmation seeds: a count (0..n-1) or a list, disjoint from seeds",
    "space": "[search.space.tableN]: reading = [values], windows = [...]",
}
DEFAULT_FIT_SEEDS = 3
DEFAULT_HELDOUT = 20  # the paper report's seeds 0..19: the tables' readings are its own runs
SAMPLERS = ("grid",)


@dataclass(frozen=True)
class FitFile:
    path: Path
    title: str
    description: str
    request: FitRequest

    @property
    def name(self) -> str:
        return self.path.stem


def is_fit(data: Any) -> bool:
    """Does a study file's data ask for a fit?"""
    search = data.get("search") if isinstance(data, dict) else None
    return isinstance(search, dict) and search.get("use") == USE


def load_fit_file(path: str | Path) -> FitFile:
    path = Path(path)
    return parse_fit(read_study_toml(path), path)


def parse_fit(data: dict[str, Any], path: Path) -> FitFile:
    where = path.name

    def fail(text: str) -> StudyError:
        return StudyError(f"{where}: {text}")

    unknown = sorted(set(data) - set(TOP))
    if unknown:
        raise fail(
            f'{unknown[0]}: not allowed with [search] use = "fit" (the cells are the paper\'s '
            f"tables); allowed: {', '.join(TOP)}"
        )
    title = data.get("title")
    if not isinstance(title, str) or not title.strip():
        raise fail(f"title = {title!r}: expected a non-empty string")
    description = data.get("description", "")
    if not isinstance(description, str):
        raise fail(f"description = {description!r}: expected a string")
    table = data["search"]
    unknown = sorted(set(table) - set(KEYS))
    if unknown:
        raise fail(f"[search] {unknown[0]}: unknown key; allowed: {', '.join(KEYS)}")
    sampler = table.get("sampler", "grid")
    if sampler not in SAMPLERS:
        raise fail(
            f"[search] sampler = {sampler!r}: a fit allows {', '.join(map(repr, SAMPLERS))} "
            "(its readings are a small discrete grid, run in full)"
        )
    tables = table.get("tables")
    if not isinstance(tables, list) or not tables:
        raise fail(f"[search] tables = {tables!r}: expected a non-empty list of 3, 5, 7")
    try:
        names = [check_table(t, "[search] tables: value") for t in tables]
    except FitError as exc:
        raise fail(str(exc)) from None
    if len(set(names)) != len(names):
        raise fail(f"[search] tables = {tables!r}: a table is listed twice")
    heldout = parse_seeds(
        table.get("heldout_seeds", DEFAULT_HELDOUT), "[search] heldout_seeds", fail
    )
    seeds = _fit_seeds(table.get("seeds", DEFAULT_FIT_SEEDS), heldout, fail)
    space = table.get("space", {})
    if not isinstance(space, dict):
        raise fail(f"[search] space = {space!r}: expected [search.space.tableN] tables")
    extra = sorted(set(space) - set(names))
    if extra:
        raise fail(f"[search.space.{extra[0]}]: not a fitted table; tables: {', '.join(names)}")
    spaces = []
    for name in names:
        given = dict(space.get(name, {})) if isinstance(space.get(name, {}), dict) else None
        if given is None:
            raise fail(f"[search.space.{name}] = {space[name]!r}: expected a table")
        windows = given.pop("windows", None)
        try:
            spaces.append(fit_space(name, given or None, windows, where=f"[search.space.{name}]"))
        except FitError as exc:
            raise fail(str(exc)) from None
    try:
        req = FitRequest(tuple(spaces), seeds, heldout, {"sampler": sampler, "file": path.name})
    except FitError as exc:
        raise fail(f"[search] {exc}") from None
    return FitFile(path, title.strip(), description.strip(), req)


def _fit_seeds(value: Any, heldout: tuple[int, ...], fail: Any) -> tuple[int, ...]:
    """A count n: the n seeds after the largest held-out seed; or a list disjoint from them."""
    key = "[search] seeds"
    if isinstance(value, int) and not isinstance(value, bool):
        if not 1 <= value <= MAX_SEEDS:
            raise fail(f"{key} = {value!r}: allowed a count 1..{MAX_SEEDS} or a list of seeds")
        start = max(heldout) + 1
        return tuple(range(start, start + value))
    return parse_seeds(value, key, fail)


def quick_request(req: FitRequest) -> FitRequest:
    """--quick: the first fit seed and the first two held-out seeds (runs are shortened by
    the plan)."""
    return FitRequest(req.spaces, req.fit_seeds[:1], req.confirm_seeds[:2], req.meta)


def execute_fit(
    file: FitFile,
    settings: RunSettings,
    *,
    progress: Any = None,
    notify: Callable[[str], None] | None = None,
    render: Callable[[Path], Any] | None = None,
) -> FitRun:
    """Run the fit of a file into settings.out (both passes; see `workbench.study.fit_run`)."""
    req = quick_request(file.request) if settings.quick else file.request
    if settings.seeds is not None:
        raise FitError(
            "--seeds: not used by a fit; give [search] seeds and heldout_seeds in the file"
        )
    owner = Owner("study", str(file.path.resolve()), file.title)
    return run_passes(
        req,
        settings,
        title=file.title,
        description=file.description,
        owner=owner,
        progress=progress,
        notify=notify,
        extra=lambda outcome: {
            "assumptions": study_assumptions(outcome.in_force),
            "settings": {"study_file": str(file.path)},
        },
        render=render,
    )


def load_fit(source: str | Path | dict[str, Any] | FitFile) -> FitFile:
    """A fit file, or a dict of the same shape (named after its title in the working
    directory)."""
    if isinstance(source, FitFile):
        return source
    if isinstance(source, dict):
        title = source.get("title")
        slug = re.sub(r"[^A-Za-z0-9_-]+", "_", title if isinstance(title, str) else "")[:60]
        path = Path.cwd() / f"{slug.strip('_') or 'fit'}.toml"
        if not is_fit(source):
            raise StudyError(f'{path.name}: a fit needs [search] use = "fit"')
        return parse_fit(source, path)
    return load_fit_file(source)


def run_fit(
    source: str | Path | dict[str, Any] | FitFile,
    *,
    quick: bool = False,
    jobs: int | None = 1,
    out: str | Path | None = None,
    render: Callable[[Path], Any] | None = None,
    **settings: Any,
) -> FitRun:
    """Run a fit from Python (a file path or a dict of the same shape), checked as on the
    command line: a bad file or setting is a UserError naming it before anything is written.
    Without `out` the results go to a temporary directory that is removed. With `jobs` > 1,
    call it under `if __name__ == "__main__":`."""
    file = load_fit(source)

    def go(directory: str | Path) -> FitRun:
        checked = run_settings(
            out=directory, seeds_max=MAX_SEEDS, quick=quick, jobs=jobs, timing_reps=None,
            **settings,
        )  # fmt: skip
        return execute_fit(file, checked, render=render)

    if out is not None:
        return go(out)
    with tempfile.TemporaryDirectory(prefix="fit-") as tmp:
        return go(tmp)
