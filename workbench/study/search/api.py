"""A search from Python: `run_search(path_or_dict, ...)` runs the `[search]` of a study file
(or of a dict of the same shape) and returns what ran (`SearchRun`: its study's meta holds
the history, the best point or worst case; `runs_frame(run)` the runs with their trial).

    from workbench.study.search.api import run_search
    run = run_search("examples/studies/tune_paper_case.toml", quick=True, out="tune.report")
    run.study.meta["controllers"][0]["best"]
"""

from __future__ import annotations

import re
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING, Any

from workbench.errors import UserError
from workbench.study.search.run import SearchRun, execute_search
from workbench.study.search.searchfile import (
    SearchFile,
    has_search,
    load_search_file,
    parse_search,
)
from workbench.study.settings import run_settings
from workbench.study.studyfile import MAX_SEEDS, StudyError, read_study_toml

if TYPE_CHECKING:
    import pandas as pd

SETTINGS = {
    "executor", "scheduler", "run_deadline_s", "step_budget_ms", "batch", "resume", "force",
    "yes", "seeds",
}  # fmt: skip


def is_search(source: Any) -> bool:
    """Whether a study file (path) or dict has a `[search]` table."""
    if isinstance(source, SearchFile):
        return True
    if isinstance(source, dict):
        return has_search(source)
    path = Path(source)
    return path.is_file() and path.suffix == ".toml" and has_search(read_study_toml(path))


def load_search(source: str | Path | dict[str, Any] | SearchFile) -> SearchFile:
    if isinstance(source, SearchFile):
        return source
    if isinstance(source, dict):
        title = source.get("title")
        slug = re.sub(r"[^A-Za-z0-9_-]+", "_", title if isinstance(title, str) else "")[:60]
        return parse_search(source, Path.cwd() / f"{slug.strip('_') or 'search'}.toml")
    if not isinstance(source, str | Path):
        raise UserError(f"study={source!r}: expected a path to a study file or a dict")
    if Path(source).is_dir():
        raise StudyError(f"study file {str(source)!r}: is a directory, expected a .toml file")
    return load_search_file(source)


def run_search(
    study: str | Path | dict[str, Any] | SearchFile,
    *,
    quick: bool = False,
    jobs: int | None = 1,
    out: str | Path | None = None,
    render: Callable[[Path], Any] | None = None,
    **settings: Any,
) -> SearchRun:
    """Run a search (checked as on the command line; a bad table or setting is a UserError
    naming it, before anything is written). Without `out` the results go to a temporary
    directory that is removed. With `jobs` > 1, call it under `if __name__ == "__main__":`."""
    unknown = sorted(set(settings) - SETTINGS)
    if unknown:
        raise UserError(
            f"run_search({unknown[0]}=...): unknown setting; allowed: quick, jobs, out, render, "
            f"{', '.join(sorted(SETTINGS))}"
        )
    file = load_search(study)

    def go(directory: str | Path) -> SearchRun:
        checked = run_settings(
            out=directory, seeds_max=MAX_SEEDS, quick=quick, jobs=jobs, timing_reps=None,
            **settings,
        )  # fmt: skip
        return execute_search(file, checked, from_dict=isinstance(study, dict), render=render)

    if out is not None:
        return go(out)
    with tempfile.TemporaryDirectory(prefix="search-") as tmp:
        return go(tmp)


def runs_frame(run: SearchRun) -> pd.DataFrame:
    """The search's runs (data/runs.csv) with their search, trial and phase."""
    from workbench.study.results import ResultStore

    with ResultStore(run.out, readonly=True) as store:
        return store.read_runs_table()


__all__ = ["SearchRun", "is_search", "load_search", "run_search", "runs_frame"]
