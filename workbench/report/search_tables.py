"""The tables of a search's report, computed from the runs (data/runs.csv) and the search's
record of which runs each trial and confirmation cell holds (the study's meta).

Each seed's score is the search's own objective (`workbench.study.search.objective`) applied
to that seed's row, so every number here can be recomputed from the rows. The held-out
confirmation pairs the tuned point's run and the default's run of the same seed (both see the
same noise: common random numbers) and gives the mean per-seed difference (tuned - default)
with its 95% t-interval (`workbench.report.tables.t_interval`, the interval the other paired
tables use).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pandas as pd

from workbench.report.tables import Results, t_interval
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


def paired(a: pd.Series, b: pd.Series) -> tuple[float, float, float, int]:
    """Mean of a - b over the seeds both have (finite), with its 95% t-interval, and n."""
    both = pd.concat([a.rename("a"), b.rename("b")], axis=1, join="inner").dropna()
    d = (both["a"] - both["b"]).to_numpy(float)
    d = d[np.isfinite(d)]
    mean, lo, hi = t_interval(d)
    return mean, lo, hi, len(d)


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
        mean, lo, hi, n = paired(a, b)
        row.update(diff_mean=mean, diff_lo=lo, diff_hi=hi, pairs=n)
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
        mean, lo, hi, n = paired(scores[k], scores[best])
        rows.append(
            {
                "controller": k,
                "heldout": values[k],
                "vs_best_mean": mean,
                "vs_best_lo": lo,
                "vs_best_hi": hi,
                "pairs": n,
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
