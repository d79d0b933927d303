"""The tables of a search's report, computed from the runs (data/runs.csv) and the search's
record of which runs each trial and confirmation cell holds (the study's meta).

Each seed's score is the search's own objective (`workbench.study.search.objective`) applied
to that seed's row, so every number here can be recomputed from the rows. The held-out
confirmation pairs the tuned point's run and the default's run of the same seed (both see the
same noise: common random numbers) and gives the mean per-seed difference (tuned - default)
and the geometric-mean ratio (tuned / default), each with its 95% interval, the seeds where the
tuned point did better and the paired test's p-value: the shared paired statistics of every
report (`workbench.report.intervals`).
"""

from __future__ import annotations

import math
from typing import Any

import pandas as pd

from workbench.report.intervals import Paired, paired_difference, paired_log_ratio
from workbench.report.tables import Results
from workbench.study.search.objective import Objective

PHASE_TUNED = "heldout-tuned"
PHASE_DEFAULT = "heldout-default"
PHASE_DEFAULT_TRAIN = "default-train"


def objective_of(meta: dict[str, Any]) -> Objective:
    o = meta["search"]["objective"]
    return Objective(
        o["metric"], o["axes"], o["over_seeds"], o["quantile"], o["direction"] == "maximize"
    )


def penalty_of(meta: dict[str, Any]) -> float:
    return float(meta.get("penalty", math.nan))


def seed_scores(res: Results, meta: dict[str, Any], record: dict[str, Any]) -> pd.Series:
    """The objective's score of each seed of a record's cell (index: seed), from the rows."""
    objective = objective_of(meta)
    ids = [r for r in record["run_ids"] if len(res.runs) and r in res.runs.index]
    rows = res.runs.loc[ids]
    values = [objective.seed_value(row, penalty_of(meta)) for row in rows.to_dict(orient="records")]
    return pd.Series(values, index=rows["seed"].astype(int).to_list(), dtype=float)


def paired(a: pd.Series, b: pd.Series, lower_is_better: bool = True) -> tuple[Paired, Paired]:
    """(difference a - b, ratio a / b) over the seeds both have, paired by seed."""
    both = pd.concat([a.rename("a"), b.rename("b")], axis=1, join="inner")
    x, y = both["a"].to_numpy(float), both["b"].to_numpy(float)
    return paired_difference(x, y, lower_is_better), paired_log_ratio(x, y, lower_is_better)


def heldout_table(res: Results, study: dict[str, Any]) -> pd.DataFrame:
    """Per tuned controller: its best point, the training value of the best point and of the
    default, the held-out means of the tuned point and the default, and the paired held-out
    difference tuned - default [95% CI] over the held-out seeds."""
    meta = study["meta"]
    objective = objective_of(meta)
    rows = []
    for c in meta.get("controllers", []):
        best = c.get("best")
        tuned, default = c.get(PHASE_TUNED), c.get(PHASE_DEFAULT)
        row: dict[str, Any] = {
            "controller": c["controller"],
            "best_trial": None if best is None else best["trial"],
            "best_point": {} if best is None else best["point"],
            "train_best": math.nan if best is None else best["value"],
            "train_default": (c.get(PHASE_DEFAULT_TRAIN) or {}).get("value", math.nan),
        }
        a = seed_scores(res, meta, tuned) if tuned else pd.Series(dtype=float)
        b = seed_scores(res, meta, default) if default else pd.Series(dtype=float)
        row["heldout_tuned"] = objective.aggregate(a.to_list()) if len(a) else math.nan
        row["heldout_default"] = objective.aggregate(b.to_list()) if len(b) else math.nan
        d, r = paired(a, b, not objective.maximize)
        row.update(diff_mean=d.estimate, diff_lo=d.lo, diff_hi=d.hi, pairs=d.n)
        row.update(ratio=r.estimate, ratio_lo=r.lo, ratio_hi=r.hi, tuned_better=d.n_better,
                   p_value=d.p_value)  # fmt: skip
        rows.append(row)
    return pd.DataFrame(rows)


def verdict_table(res: Results, study: dict[str, Any]) -> pd.DataFrame:
    """The tuned controllers on the held-out seeds, best first, each paired with the best one
    (difference other - best, per seed, 95% CI): which tuned controller wins, and by how much
    beyond the seeds' luck."""
    meta = study["meta"]
    objective = objective_of(meta)
    scores = {}
    for c in meta.get("controllers", []):
        tuned = c.get(PHASE_TUNED)
        if tuned:
            scores[c["controller"]] = seed_scores(res, meta, tuned)
    if not scores:
        return pd.DataFrame()
    values = {k: objective.aggregate(v.to_list()) for k, v in scores.items()}
    order = sorted(values, key=lambda k: values[k] if values[k] == values[k] else math.inf)
    best = order[0]
    rows = []
    for k in order:
        d, r = paired(scores[k], scores[best])
        rows.append(
            {
                "controller": k,
                "heldout": values[k],
                "vs_best_mean": d.estimate,
                "vs_best_lo": d.lo,
                "vs_best_hi": d.hi,
                "vs_best_ratio": r.estimate,
                "vs_best_ratio_lo": r.lo,
                "vs_best_ratio_hi": r.hi,
                "pairs": d.n,
                "p_value": d.p_value,
            }  # fmt: skip
        )
    return pd.DataFrame(rows)


def trials_table(meta: dict[str, Any]) -> pd.DataFrame:
    """Every trial of every searched study: number, point, value, best so far."""
    rows = []
    for s in meta.get("studies", []):
        for h in s["history"]:
            rows.append(
                {
                    "search": s["name"],
                    "trial": h["trial"],
                    "state": h["state"],
                    **{f"param {k}": v for k, v in h["point"].items()},
                    "value": h["value"],
                    "best_so_far": h["best_so_far"],
                }  # fmt: skip
            )
    return pd.DataFrame(rows)
