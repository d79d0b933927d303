"""Run a study from Python: `run_study(path_or_dict) -> DataFrame` (one row per run).

    from workbench.study.api import run_study
    runs = run_study("examples/studies/sampling_time.toml", quick=True, jobs=2)
    runs.groupby(["controller", "T"])["rms_steady_x"].mean()

`execute_study` is the shared core of `run_study` and `python -m workbench study`: load and
validate the study (nothing is written if it is bad), expand it into cells and run them through
the one engine entry point (`workbench.study.engine.run_engine`) with the settings object that
`compare` uses too. Rendering the HTML report is the report layer's job (the caller passes
`render`; `python -m workbench report --out OUT` re-renders).

A study's report goes next to its file by default (`<dir>/<stem>.report/`), so two study files
with the same name in different folders never share a directory, and a study never writes into
the repository's committed `reports/` unless told to with `--out` (and `--force`: that
directory holds the paper's report, which a study may not replace silently).
"""

from __future__ import annotations

import re
import tempfile
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

from workbench.errors import UserError
from workbench.sim.frame_rows import hashable_row
from workbench.sim.registry import controller_entries
from workbench.study.assumptions import study_assumptions
from workbench.study.base import Study
from workbench.study.engine import Job, Outcome, run_engine
from workbench.study.experiment_manifest import cell_run_ids
from workbench.study.experiments import Plan
from workbench.study.outdir import Owner
from workbench.study.settings import RunSettings, run_settings
from workbench.study.studyfile import (
    MAX_SEEDS,
    StudyError,
    StudyFile,
    load_study_file,
    parse_study,
    to_study,
)

if TYPE_CHECKING:  # pandas is imported where a DataFrame is built: the CLI starts without it
    import pandas as pd

REPORT_SUFFIX = ".report"


@dataclass
class StudyRun:
    """What `execute_study` ran: the file, the study (its cells) and the engine's outcome."""

    file: StudyFile
    study: Study
    outcome: Outcome
    out: Path


def default_out(path: str | Path) -> Path:
    """`<dir>/<stem>.report/` beside the study file."""
    path = Path(path)
    return path.with_name(path.stem + REPORT_SUFFIX)


def load_study(source: str | Path | dict[str, Any] | StudyFile) -> StudyFile:
    """A study file, or a dict of the same shape as the TOML file (paths in it are relative
    to the working directory); a study already loaded is itself (a big sweep is read once)."""
    if isinstance(source, StudyFile):
        return source
    if isinstance(source, dict):
        title = source.get("title")
        slug = re.sub(r"[^A-Za-z0-9_-]+", "_", title if isinstance(title, str) else "")[:60]
        return parse_study(source, Path.cwd() / f"{slug.strip('_') or 'study'}.toml")
    if not isinstance(source, (str, Path)):
        raise UserError(f"study={source!r}: expected a path to a study file or a dict")
    if Path(source).is_dir():
        raise StudyError(f"study file {str(source)!r}: is a directory, expected a .toml file")
    return load_study_file(source)


def study_owner(file: StudyFile, from_dict: bool) -> Owner:
    identity = f"python:{file.title}" if from_dict else str(file.path.resolve())
    return Owner("study", identity, file.title)


def execute_study(
    source: str | Path | dict[str, Any] | StudyFile,
    settings: RunSettings,
    *,
    progress: Any = None,
    notify: Callable[[str], None] | None = None,
    render: Callable[[Path], Any] | None = None,
) -> StudyRun:
    """Validate, run and write OUT/data through the engine (resumable), then `render`."""
    file = load_study(source)
    chosen = None if settings.seeds is None else tuple(range(settings.seeds))
    study = to_study(file, quick=settings.quick, seeds=chosen)
    entries = controller_entries(list(file.sources))
    plan = Plan(seeds=tuple(study.meta["seeds"]), quick=settings.quick)
    job = Job([study], plan, entries, study_owner(file, isinstance(source, dict)), file.sources)
    studies, outcome = run_engine(
        job,
        settings,
        progress=progress,
        notify=notify,
        extra=lambda outcome: {
            "assumptions": study_assumptions(outcome.in_force),
            "settings": {"study_file": str(file.path)},
        },
        render=render,
    )
    return StudyRun(file, studies[0], outcome, settings.out)


def runs_frame(run: StudyRun) -> pd.DataFrame:
    """One row per (cell, seed): study, scenario and controller labels, swept values, seed,
    the run's identity (scenario digest, spec key, run id) and every metric of the run. Every
    value is hashable (`workbench.sim.frame_rows`): a swept vector is a tuple and one column
    per axis (`current_y`), so the frame groups by any column."""
    rows = run.outcome.rows
    out = []
    exp = run.study.experiments[0]
    for cell in exp.cells:
        ids = cell_run_ids(cell, run.outcome.version)
        for seed, rid in zip(cell.seeds, ids, strict=True):
            metrics = rows.get(rid, {"status": "missing"})
            out.append(
                hashable_row(
                    {
                        "study": run.study.name,
                        **cell.labels,
                        "seed": seed,
                        "scenario_digest": cell.scenario.digest(),
                        "spec_key": cell.spec.key(),
                        "run_id": rid,
                        **{k: v for k, v in metrics.items() if k not in _IDENTITY},
                    }
                )
            )
    import pandas as pd

    return pd.DataFrame(out)


_IDENTITY = {"scenario", "controller", "seed", "label", "run_id", "spec_key", "scenario_digest"}


def run_study(
    study: str | Path | dict[str, Any],
    *,
    seeds: int | None = None,
    quick: bool = False,
    jobs: int | None = 1,
    out: str | Path | None = None,
    **settings: Any,
) -> pd.DataFrame:
    """Run a study (a file path, or a dict of the same shape as the TOML file) and return its
    runs (see `runs_frame`).

    `seeds` overrides the study's (a count: seeds 0..n-1); `quick` shortens every run to a
    tenth and uses the first 2 seeds; `jobs` worker processes (None: one per core); `out`
    keeps the results (OUT/data, resumable; render with `python -m workbench report --out
    OUT`); without it they go to a temporary directory that is removed. Any other setting of
    `workbench.study.settings.RunSettings` may be given by name (`run_deadline_s`,
    `step_budget_ms`, `resume`, `batch`, `timing_reps`, `executor`, `scheduler`, `force`),
    checked as on the command line. A bad study or setting raises a UserError (one line naming
    the key) before anything is written. With `jobs` > 1 the workers are new processes that
    import the calling script: call `run_study` under `if __name__ == "__main__":`."""
    unknown = sorted(set(settings) - _API_SETTINGS)
    if unknown:
        raise UserError(
            f"run_study({unknown[0]}=...): unknown setting; allowed: "
            f"seeds, quick, jobs, out, {', '.join(sorted(_API_SETTINGS))}"
        )
    settings.setdefault("timing_reps", 3)

    def go(directory: str | Path) -> pd.DataFrame:
        checked = run_settings(
            out=directory, seeds=seeds, seeds_max=MAX_SEEDS, quick=quick, jobs=jobs, **settings
        )
        return runs_frame(execute_study(study, checked))

    if out is not None:
        return go(out)
    with tempfile.TemporaryDirectory(prefix="study-") as tmp:
        return go(tmp)


_API_SETTINGS = {
    "executor",
    "scheduler",
    "run_deadline_s",
    "step_budget_ms",
    "batch",
    "timing_reps",
    "resume",
    "force",
    "yes",
}

__all__ = ["StudyRun", "default_out", "execute_study", "load_study", "run_study", "runs_frame"]
