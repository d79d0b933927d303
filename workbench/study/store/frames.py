"""`load_results(DIR)`: the runs of an output directory as a pandas DataFrame, from its results
database, with the study's labels: what `run_study` returned, without running anything.

    import workbench
    runs = workbench.load_results("reports/studies/sampling_time")
    runs.groupby(["controller", "T"])["rms_steady_x"].mean()
"""

from __future__ import annotations

import warnings
from pathlib import Path
from typing import TYPE_CHECKING, Any

from workbench.study.store.database import ResultStore
from workbench.study.store.sql import StoreError

if TYPE_CHECKING:
    import pandas as pd

# a run's identity: in the frame once, from the cell (the metrics row repeats it)
IDENTITY = ("scenario", "controller", "seed", "label", "run_id", "spec_key", "scenario_digest")


def load_results(out: str | Path) -> pd.DataFrame:
    """One row per (experiment, cell, seed) of the report in `out`: study and experiment names,
    the cell's labels (scenario, swept values, controller, ...), seed, the run's identity
    (scenario digest, spec key, run id) and every metric of the run; a seed without a stored
    run has status "missing". A study's hidden zero-force reference (an experiment marked
    `reference`) is left out, as `run_study` leaves it out; `data/runs.csv` holds its runs. A
    one-line StoreError if `out` holds no results."""
    import pandas as pd

    store = ResultStore(out, readonly=True)
    if not store.exists():
        raise StoreError(f"{store.path}: no results database; run `compare` or `study` first")
    with store:
        notice = store.upgrade()
        if notice:
            warnings.warn(notice, stacklevel=2)
        manifest = store.validate()
        runs = store.read_runs_table()
    cells = pd.DataFrame(_cell_records(manifest))
    if cells.empty:
        return cells
    metrics = runs.drop(columns=[c for c in IDENTITY if c != "run_id" and c in runs])
    frame = cells.merge(metrics, on="run_id", how="left", sort=False)
    if "status" in frame:
        frame["status"] = frame["status"].fillna("missing")
    return frame


def _cell_records(manifest: dict[str, Any]) -> list[dict[str, Any]]:
    study_of = {
        name: s.get("name", "") for s in manifest.get("studies", []) for name in s["experiments"]
    }
    records = []
    for exp in manifest["experiments"]:
        if exp.get("reference"):
            continue
        for cell in exp["cells"]:
            ids = cell["run_ids"] or [None] * len(cell["seeds"])
            for seed, rid in zip(cell["seeds"], ids, strict=True):
                records.append(
                    {
                        "study": study_of.get(exp["name"], ""),
                        "experiment": exp["name"],
                        **cell["labels"],
                        "seed": seed,
                        "scenario_digest": cell["scenario_digest"],
                        "spec_key": cell["spec_key"],
                        "run_id": rid,
                    }
                )
    return records
