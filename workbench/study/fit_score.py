"""The score of a fit: how far a combination's cells are from the paper's, from the rows.

Per paper value (controller x noise case x N x axis of the table) ours is the mean over the
cell's seeds of the RMS on the window; the ratio is ours / paper. The distance of a combination
is the root mean square of ln(ours / paper) over every value of the table:

    d = sqrt( mean_i ln(ours_i / paper_i)^2 )

so d = 0 is the paper exactly and exp(d) a typical factor between the two. A value reproduces
when 0.8 <= ratio <= 1.25, the report's band (symmetric in the log: |ln ratio| <= ln 1.25). A
cell with a run that failed or diverged has no value, and a combination with a value missing
has an infinite distance: a reading under which a run of the table diverges is not the paper's.
A combination is realizable when none of its choices is an oracle (`workbench.study.fit`) and
no run of it used the simulator's true state (`used_oracle`).

Used by the fit's run (to choose what to confirm) and by the report (every number it shows),
both from the stored rows.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pandas as pd

AXES = ("x", "y", "z")
BAND = (0.8, 1.25)  # the report's "reproduces" band (workbench.report.tables.AGREE_LOW/HIGH)


def window_column(window: str, axis: str) -> str:
    """The runs-table column of a fit window on one axis."""
    return f"rms_{window}_{axis}"  # whole, steady, from_10s -> rms_from_10s_x (sim.metrics)


def window_start(window: str) -> float:
    """The start of a from_Ns window (0 for whole and steady: always inside the run)."""
    return float(window[len("from_") : -1]) if window.startswith("from_") else 0.0


def log_distance(ours: Any, paper: Any) -> float:
    """sqrt(mean ln(ours/paper)^2); inf if any value is missing, not positive or infinite."""
    a, b = np.asarray(ours, float), np.asarray(paper, float)
    if not len(a) or not (np.isfinite(a).all() and (a > 0).all() and (b > 0).all()):
        return math.inf
    return float(np.sqrt(np.mean(np.log(a / b) ** 2)))


KEYS = ["trial", "controller", "noise_case", "ensemble_N"]
NO_N = -1.0  # ensemble_N of a cell without an ensemble, as a join key (NaN never joins)


def _normalized(frame: pd.DataFrame) -> pd.DataFrame:
    """The cell key columns as join keys: controller text, case int, N float (NO_N: none)."""
    out = frame.copy()
    out["controller"] = out["controller"].astype(str)
    out["noise_case"] = out["noise_case"].astype(int)
    out["ensemble_N"] = pd.to_numeric(out["ensemble_N"], errors="coerce").fillna(NO_N)
    return out


def cell_means(runs: pd.DataFrame, windows: tuple[str, ...]) -> pd.DataFrame:
    """Per (trial, controller, case, N): seeds, ok seeds, oracle use and the mean of every
    window's column on each axis over the seeds (NaN when any run of the cell is not ok, or
    the window starts after the run ends).

    `runs` has one row per run with columns trial, controller, noise_case, ensemble_N, status,
    used_oracle and duration (optional) and the window columns."""
    r = _normalized(runs)
    r["_ok"] = r["status"] == "ok"
    oracle = r["used_oracle"] if "used_oracle" in r else pd.Series(False, index=r.index)
    r["_oracle"] = oracle.astype(str).isin(["True", "true"])
    r["_duration"] = r["duration"].astype(float) if "duration" in r else math.inf
    groups = r.groupby(KEYS, sort=False)
    out = groups.agg(
        seeds=("_ok", "size"),
        ok=("_ok", "sum"),
        used_oracle=("_oracle", "any"),
        duration=("_duration", "min"),
    )
    complete = (out["ok"] == out["seeds"]) & (out["seeds"] > 0)
    for w in windows:
        usable = complete & (window_start(w) < out["duration"])
        for ax in AXES:
            col = window_column(w, ax)
            if col not in r:
                out[f"{w}_{ax}"] = math.nan
                continue
            mean = r[col].astype(float).groupby([r[k] for k in KEYS], sort=False).mean()
            out[f"{w}_{ax}"] = mean.where(usable)
    out = out.reset_index()
    out["ok"] = out["ok"].astype(int)
    out["used_oracle"] = out["used_oracle"].astype(bool)
    return out.drop(columns="duration")


def paper_values(paper: pd.DataFrame, table: str) -> pd.DataFrame:
    """The table's RMS values: controller, noise_case, ensemble_N, axis, paper."""
    rows = paper[(paper["table"] == table) & paper["metric"].astype(str).str.startswith("rms")]
    rows = rows[rows["value"].notna()]  # a value the paper does not print (linear z)
    out = rows[["controller", "noise_case", "ensemble_N", "axis"]].copy()
    out["paper"] = rows["value"].astype(float)
    return _normalized(out.reset_index(drop=True))


def value_ratios(means: pd.DataFrame, values: pd.DataFrame, window: str) -> pd.DataFrame:
    """Per (trial, paper value), trials in order and values in the paper's: ours on the
    window, the paper's and the ratio (NaN where the cell has no value)."""
    cols = {f"{window}_{a}": a for a in AXES}
    long = means.melt(id_vars=KEYS, value_vars=list(cols), var_name="axis", value_name="ours")
    long["axis"] = long["axis"].map(cols)
    trials = pd.DataFrame({"trial": list(dict.fromkeys(means["trial"]))})
    out = trials.merge(values, how="cross").merge(long, on=[*KEYS, "axis"], how="left")
    out.insert(1, "window", window)
    out["ours"] = out["ours"].astype(float)
    out["ratio"] = out["ours"] / out["paper"]
    out["ensemble_N"] = out["ensemble_N"].where(out["ensemble_N"] != NO_N)
    return out[["trial", "window", *KEYS[1:], "axis", "paper", "ours", "ratio"]]


def reproduces(ratio: Any) -> Any:
    r = np.asarray(ratio, float)
    return np.isfinite(r) & (r >= BAND[0]) & (r <= BAND[1])


def scores(
    runs: pd.DataFrame,
    paper: pd.DataFrame,
    table: str,
    windows: tuple[str, ...],
    oracle_trials: set[str] = frozenset(),  # type: ignore[assignment]
) -> tuple[pd.DataFrame, pd.DataFrame]:
    """(per (trial, window): distance, values, with a value, reproduce, reproduce per paper
    controller, realizable; per (trial, window, value): the ratios), best distance first
    (stable: the tables' readings and the paper's window first among equals)."""
    means = cell_means(runs, windows)
    values = paper_values(paper, table)
    ratios = pd.concat([value_ratios(means, values, w) for w in windows], ignore_index=True)
    oracle_runs = set(means.loc[means["used_oracle"], "trial"])
    r = ratios.copy()
    ratio = r["ratio"].astype(float).to_numpy()
    r["_has"] = np.isfinite(ratio) & (ratio > 0)
    with np.errstate(divide="ignore", invalid="ignore"):
        r["_log2"] = np.where(r["_has"], np.log(np.where(r["_has"], ratio, 1.0)) ** 2, np.nan)
    r["_good"] = reproduces(ratio)
    keys = ["trial", "window"]
    table_scores = r.groupby(keys, sort=False).agg(
        values=("paper", "size"),
        **{"with value": ("_has", "sum")},
        reproduce=("_good", "sum"),
        _mean=("_log2", "mean"),
    )
    full = table_scores["with value"] == table_scores["values"]
    table_scores.insert(0, "distance", np.where(full, np.sqrt(table_scores["_mean"]), math.inf))
    table_scores = table_scores.drop(columns="_mean").reset_index()
    for col in ("with value", "reproduce"):
        table_scores[col] = table_scores[col].astype(int)
    realizable = ~table_scores["trial"].isin(set(oracle_trials) | oracle_runs)
    table_scores["realizable"] = realizable.to_numpy()
    per = r.groupby([*keys, "controller"], sort=False).agg(
        reproduce=("_good", "sum"), values=("paper", "size")
    )
    for ctrl in dict.fromkeys(r["controller"]):
        mine = per.xs(ctrl, level="controller")
        for what in ("reproduce", "values"):
            col = mine[what].reindex(pd.MultiIndex.from_frame(table_scores[keys]))
            table_scores[f"{what} {ctrl}"] = col.fillna(0).astype(int).to_numpy()
    table_scores = table_scores.sort_values("distance", kind="stable").reset_index(drop=True)
    return table_scores, ratios


def closest(table_scores: pd.DataFrame, realizable: bool = False) -> dict[str, Any] | None:
    """The first finite-distance row (of the realizable ones if asked), or None."""
    s = table_scores[np.isfinite(table_scores["distance"].astype(float))]
    if realizable:
        s = s[s["realizable"]]
    return None if s.empty else s.iloc[0].to_dict()
