"""Run a fit (`workbench.study.fit`) through the engine, in two passes in one output directory.

1. The grid: every combination of every table on the fit seeds, all in one engine call (the
   engine runs each unique run once, batched where the law allows, on its executor; runs shared
   by several combinations or tables are one run). Each combination is scored on every window
   from the stored rows (`workbench.study.fit_score`).
2. The confirmation: per table, the tables' readings, the closest combination and the closest
   realizable one (chosen on the fit seeds, with their windows) re-run on the held-out confirm
   seeds. The second call reuses the first's runs from the results database (resume).

The manifest holds both passes' experiments and the fit in the study's meta, so the report
recomputes every number from the stored runs (`workbench.report.fit_outcome`).
"""

from __future__ import annotations

import dataclasses
from importlib import resources
from typing import Any

import pandas as pd

from workbench.sim.registry import controller_entries
from workbench.study.base import Study
from workbench.study.engine import Job, Outcome, run_engine
from workbench.study.experiment_manifest import cell_run_ids
from workbench.study.experiments import Experiment, Plan
from workbench.study.fit import (
    FitRequest,
    confirm_experiment,
    fit_experiments,
    request_meta,
)
from workbench.study.fit_readings import unrealizable
from workbench.study.fit_score import closest, scores
from workbench.study.outdir import Owner
from workbench.study.settings import RunSettings

SECTION = "fit"


def paper_frame() -> pd.DataFrame:
    """The paper's tables (the package's copy of paper_tables.csv)."""
    with resources.files("workbench").joinpath("data/paper_tables.csv").open() as fh:
        return pd.read_csv(fh)


def experiment_runs(
    experiments: list[Experiment], rows: dict[str, dict[str, Any]], version: str
) -> pd.DataFrame:
    """One row per run of the experiments' cells, with the trial (experiment name) and the
    cell's paper key: the frame `fit_score.scores` reads."""
    out = []
    for exp in experiments:
        for cell in exp.cells:
            for rid in cell_run_ids(cell, version):
                row = rows.get(rid)
                if row is None:
                    continue
                out.append(
                    {
                        **row,
                        "trial": exp.name,
                        "controller": cell.labels["controller"],
                        "noise_case": cell.labels["case"],
                        "ensemble_N": cell.labels["N"],
                    }
                )
    return pd.DataFrame(out)


def oracle_trials(meta_table: dict[str, Any]) -> set[str]:
    """The trials of a table whose combination has an oracle choice."""
    return {
        name
        for name, combo in zip(meta_table["trials"], meta_table["combinations"], strict=True)
        if unrealizable(combo)
    }


def choose(
    meta_table: dict[str, Any], runs: pd.DataFrame, paper: pd.DataFrame
) -> dict[str, dict[str, Any]]:
    """Per CONFIRMED: the trial, its combination and window, chosen on the fit seeds (the
    default: the tables' readings on the paper's window)."""
    table = meta_table["table"]
    windows = tuple(meta_table["windows"])
    mine = runs[runs["trial"].isin(meta_table["trials"])] if len(runs) else runs
    ranked, _ = scores(mine, paper, table, windows, oracle_trials(meta_table))
    combos = dict(zip(meta_table["trials"], meta_table["combinations"], strict=True))
    first = meta_table["trials"][0]
    window = meta_table["paper_window"]
    out = {"default": {"trial": first, "window": window if window in windows else windows[0]}}
    for which, real in (("best", False), ("realizable", True)):
        row = closest(ranked, realizable=real) if len(ranked) else None
        if row is not None:
            out[which] = {"trial": row["trial"], "window": row["window"]}
    for choice in out.values():
        choice["combination"] = combos[choice["trial"]]
    return out


def fit_study(
    req: FitRequest, plan: Plan, paper: pd.DataFrame, title: str, description: str = ""
) -> Study:
    """The grid alone (the first pass)."""
    exps = tuple(fit_experiments(req, plan, paper))
    return Study("fit", title, SECTION, exps, description, meta=request_meta(req))


def with_confirmation(
    study: Study,
    req: FitRequest,
    plan: Plan,
    paper: pd.DataFrame,
    chosen: dict[str, dict[str, dict[str, Any]]],
) -> Study:
    """The grid and the confirmation experiments of the chosen combinations (second pass)."""
    extra = [
        confirm_experiment(req, table, which, choice["combination"], plan, paper)
        for table, per in chosen.items()
        for which, choice in per.items()
    ]
    meta = {**study.meta, "chosen": chosen}
    return dataclasses.replace(study, experiments=study.experiments + tuple(extra), meta=meta)


@dataclasses.dataclass
class FitRun:
    study: Study
    outcome: Outcome


def run_passes(
    req: FitRequest,
    settings: RunSettings,
    *,
    title: str,
    owner: Owner,
    description: str = "",
    progress: Any = None,
    notify: Any = None,
    extra: Any = None,
    render: Any = None,
) -> FitRun:
    """Both passes in `settings.out`; `render` once, after the second."""
    plan = Plan(seeds=req.confirm_seeds, quick=settings.quick)
    paper = paper_frame()
    entries = controller_entries([])
    first = fit_study(req, plan, paper, title, description)
    studies, outcome = run_engine(
        Job([first], plan, entries, owner),
        settings,
        progress=progress,
        notify=notify,
        extra=extra,
    )
    runs = experiment_runs(list(studies[0].experiments), outcome.rows, outcome.version)
    chosen = {t["table"]: choose(t, runs, paper) for t in first.meta["tables"]}
    second = with_confirmation(first, req, plan, paper, chosen)
    again = dataclasses.replace(settings, resume=True)
    studies, outcome = run_engine(
        Job([second], plan, entries, owner),
        again,
        progress=progress,
        notify=notify,
        extra=extra,
        render=render,
    )
    return FitRun(studies[0], outcome)
