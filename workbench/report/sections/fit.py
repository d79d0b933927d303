"""A fit of the paper's readings (renderer kind "fit"): the outcome per table, then each
table's space, the per-value ratios of the confirmed combinations and the grid's closest."""

from __future__ import annotations

from typing import Any

import pandas as pd

from workbench.report import fit_blocks
from workbench.report.blocks import Section, Writer, para, section
from workbench.report.fit_figures import fig_fit_ratios
from workbench.report.fit_outcome import confirmed
from workbench.report.tables import Results
from workbench.study.results import atomic_write_text

TRIAL_RUNS = "fit_trial_runs"


def trial_runs(res: Results) -> pd.DataFrame:
    """Every trial's runs (a run several trials share is listed under each): trial, cell and
    seed with the run id, the key into data/runs.csv (a trial's readings: the grid tables)."""
    rows = [
        (exp["name"], c["labels"]["controller"], c["labels"]["case"], c["labels"]["N"], s, rid)
        for exp in res.experiments("fit")
        for c in exp["cells"]
        for s, rid in zip(c["seeds"], c["run_ids"], strict=True)
    ]
    out = pd.DataFrame(rows, columns=["trial", "controller", "case", "N", "seed", "run_id"])
    out["N"] = out["N"].astype("Int64")
    return out


def render(res: Results, w: Writer, study: dict[str, Any]) -> list[Section]:
    meta = study.get("meta", {})
    blocks = fit_blocks.outcome_blocks(res, meta, w, "fit_", verdict="verdict")
    for table in meta.get("tables", []):
        conf = confirmed(res, meta, table)
        if conf:
            name = fit_blocks.TABLE_NAMES.get(table["table"], table["table"])
            title = f"{name}: ours / paper per value, held-out seeds"
            fig = fig_fit_ratios(conf, title)
            blocks.append(w.figure(f"fit_{table['table']}_ratios", fig, title))
    runs = trial_runs(res)
    if len(runs):
        atomic_write_text(w.out / "tables" / f"{TRIAL_RUNS}.csv", runs.to_csv(index=False))
        w.tables.append(TRIAL_RUNS)
        blocks.append(
            para(
                f"Every trial's runs: tables/{TRIAL_RUNS}.csv (trial, cell, seed and run id, "
                "the key into data/runs.csv; a run several combinations share is "
                f"simulated once and listed under each: {len(runs)} rows, "
                f"{runs['run_id'].nunique()} runs)."
            )
        )
    blocks += fit_blocks.table_blocks(res, meta, w, "fit_")
    return [section("fit", "Which readings of the paper come closest to its tables", blocks)]
