"""Statistics of the beyond-the-paper grids: tidy rows per run, 3-D RMS, means with intervals,
ratios paired per seed, sensitivity, KF vs EnKF, and the section's tables. Pure functions of
the metric rows (a DataFrame)."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pandas as pd

from workbench.study.beyond_grids import (
    AXES,
    ENKF,
    KF,
)


def add_3d(frame: pd.DataFrame) -> pd.DataFrame:
    """Adds rms_{whole,steady}_3d = RMS of the Euclidean position error (sqrt of the sum of the
    per-axis mean squares), one number per run for figures and sentences."""
    out = frame.copy()
    for kind in ("whole", "steady"):
        cols = [f"rms_{kind}_{a}" for a in AXES]
        out[f"rms_{kind}_3d"] = np.sqrt((out[cols].astype(float) ** 2).sum(axis=1, min_count=3))
    return out


def rows_of(results: Any, experiment: str) -> pd.DataFrame:
    """Tidy rows of one experiment from a `workbench.tables.Results`: the cell's labels as
    columns, one row per run (status included; unavailable cells have no rows)."""
    exp = results.experiment(experiment)
    if exp is None:
        return pd.DataFrame()
    parts = []
    for cell in exp["cells"]:
        runs = results.cell_runs(cell)
        if not len(runs):
            continue
        runs = runs.reset_index(drop=True).copy()
        for key, value in cell["labels"].items():
            runs[key] = value
        if "steady_start" in cell:
            runs["steady_start"] = cell["steady_start"]
        parts.append(runs)
    if not parts:
        return pd.DataFrame()
    return add_3d(pd.concat(parts, ignore_index=True))


def summarize(rows: pd.DataFrame, by: list[str], metric: str = "rms_steady_3d") -> pd.DataFrame:
    """Mean, 95% interval (`intervals.mean_interval`, on the log scale: an RMS cannot go below
    zero) and run counts of `metric` per group; failed or diverged runs are counted, never
    averaged."""
    from workbench.report.intervals import mean_interval

    out = []
    for key, g in rows.groupby(by, sort=False):
        key = key if isinstance(key, tuple) else (key,)
        ok = g[g["status"] == "ok"]
        mean, lo, hi = mean_interval(ok[metric]) if len(ok) else (math.nan,) * 3
        out.append(
            {
                **dict(zip(by, key, strict=True)),
                "mean": mean,
                "lo": lo,
                "hi": hi,
                "ok": len(ok),
                "runs": len(g),
            }
        )
    return pd.DataFrame(out)


def paired_ratio(
    rows: pd.DataFrame, a: dict[str, Any], b: dict[str, Any], metric: str = "rms_steady_3d"
) -> tuple[float, float, float, int]:
    """Geometric mean over seeds of metric(a) / metric(b), with its 95% interval on the log
    scale (`intervals.paired_log_ratio`, the method of every report) and the number of pairs:
    the seeds where both runs are ok (common random numbers make them pairs, so the noise
    realisation both share cancels). NaN and 0 pairs if there are none."""
    from workbench.report.intervals import paired_log_ratio

    def pick(sel: dict[str, Any]) -> pd.Series:
        m = rows["status"] == "ok"
        for k, v in sel.items():
            m &= rows[k] == v
        values = rows.loc[m].set_index("seed")[metric].astype(float)
        return values.groupby(level=0).first()  # a run shared by two cells counts once

    x, y = pick(a), pick(b)
    seeds = sorted(set(x.index) & set(y.index))
    if not seeds:
        return math.nan, math.nan, math.nan, 0
    r = paired_log_ratio(x.loc[seeds].to_numpy(), y.loc[seeds].to_numpy())
    return r.estimate, r.lo, r.hi, r.n


def ratio_to_nominal(rows: pd.DataFrame, metric: str = "rms_steady_3d") -> pd.DataFrame:
    """Per controller, parameter and scale: paired ratio to the same controller at x1."""
    out = []
    for (ctrl, param), g in rows.groupby(["controller", "parameter"], sort=False):
        for s in sorted(set(g["scale"])):
            r, lo, hi, n = paired_ratio(g, {"scale": s}, {"scale": 1.0}, metric)
            out.append(
                {
                    "controller": ctrl,
                    "parameter": param,
                    "scale": s,
                    "mean": r,
                    "lo": lo,
                    "hi": hi,
                    "pairs": n,
                }
            )
    return pd.DataFrame(out)


def sensitivity(rows: pd.DataFrame, metric: str = "rms_steady_3d") -> pd.DataFrame:
    """Per controller and parameter: the worst ratio RMS(scale) / RMS(nominal) over the sweep
    (paired per seed), and at which scale."""
    out = []
    if rows.empty:
        return pd.DataFrame()
    for (ctrl, param), g in rows.groupby(["controller", "parameter"], sort=False):
        worst = (math.nan, math.nan, math.nan, 0)
        at = math.nan
        for s in sorted(set(g["scale"]) - {1.0}):
            r = paired_ratio(g, {"scale": s}, {"scale": 1.0}, metric)
            if np.isfinite(r[0]) and not (abs(r[0] - 1) <= abs(worst[0] - 1)):
                worst, at = r, s
        out.append(
            {
                "controller": ctrl,
                "parameter": param,
                "worst_ratio": worst[0],
                "lo": worst[1],
                "hi": worst[2],
                "at_scale": at,
                "pairs": worst[3],
            }
        )
    return pd.DataFrame(out)


def kf_vs_enkf(rows: pd.DataFrame, group: list[str], metric: str = "rms_steady_3d") -> pd.DataFrame:
    """Per scenario group: EnKF-TDE / KF-TDE (paired), and whether 1 is inside the interval."""
    out = []
    for key, g in rows.groupby(group, sort=False):
        key = key if isinstance(key, tuple) else (key,)
        r, lo, hi, n = paired_ratio(g, {"controller": ENKF}, {"controller": KF}, metric)
        if n:
            inside = bool(lo <= 1.0 <= hi) if np.isfinite(lo) else None
            out.append(
                {
                    **dict(zip(group, key, strict=True)),
                    "ratio": r,
                    "lo": lo,
                    "hi": hi,
                    "pairs": n,
                    "one_inside": inside,
                }
            )
    return pd.DataFrame(out)


# --- the report section ---------------------------------------------------------------------------


def sweep_table(rows: pd.DataFrame, parameter: str) -> pd.DataFrame:
    """Controllers x scales of one parameter: mean 3-D steady RMS (m), and the worst ratio."""
    sub = rows[rows["parameter"] == parameter]
    if sub.empty:
        return pd.DataFrame()
    s = summarize(sub, ["controller", "scale"])
    table = s.pivot(index="controller", columns="scale", values="mean")
    table = table.reindex([c for c in dict.fromkeys(sub["controller"]) if c in table.index])
    table.columns = [f"x{c:g}" for c in table.columns]
    sens = sensitivity(sub).set_index("controller")
    table["worst ratio to x1"] = sens["worst_ratio"]
    table["at"] = sens["at_scale"].map(lambda v: f"x{v:g}" if np.isfinite(v) else "-")
    return table.reset_index()


def disturbance_table(rows: pd.DataFrame, noise: str) -> pd.DataFrame:
    """Controllers x disturbances: mean 3-D steady RMS (m); effort and saturation beside."""
    sub = rows[rows["noise"] == noise]
    if sub.empty:
        return pd.DataFrame()
    order = list(dict.fromkeys(sub["controller"]))
    rms = summarize(sub, ["controller", "disturbance"]).pivot(
        index="controller", columns="disturbance", values="mean"
    )
    rms = rms[list(dict.fromkeys(sub["disturbance"]))].reindex(order)
    rms.columns = [f"RMS 3-D, {c} (m)" for c in rms.columns]
    ok = sub[sub["status"] == "ok"]
    none = ok[ok["disturbance"] == "none"].groupby("controller")["effort"].mean()
    sat_name = next((d for d in sub["disturbance"].unique() if d.startswith("saturation")), None)
    rms["effort, none (N)"] = none.reindex(order)
    if sat_name is not None:
        frac = ok[ok["disturbance"] == sat_name].groupby("controller")["saturation"].mean()
        rms[f"steps saturated, {sat_name}"] = frac.reindex(order)
    return rms.reset_index()
