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


def _key(controller: Any, case: Any, n: Any) -> tuple[str, int, int | None]:
    return (str(controller), int(case), None if n is None or n != n else int(n))


def cell_means(runs: pd.DataFrame, windows: tuple[str, ...]) -> pd.DataFrame:
    """Per (trial, controller, case, N): seeds, ok seeds, oracle use and the mean of every
    window's column on each axis over the ok seeds (NaN when any run of the cell is not ok).

    `runs` has one row per run with columns trial, controller, noise_case, ensemble_N, status,
    used_oracle (optional) and the window columns."""
    rows = []
    keys = ["trial", "controller", "noise_case", "ensemble_N"]
    for key, g in runs.groupby(keys, sort=False, dropna=False):
        ok = g[g["status"] == "ok"]
        complete = len(ok) == len(g) and len(g) > 0
        oracle = "used_oracle" in g and g["used_oracle"].astype(str).isin(["True", "true"]).any()
        row: dict[str, Any] = dict(zip(keys, key, strict=True))
        row.update(seeds=len(g), ok=len(ok), used_oracle=bool(oracle))
        duration = float(g["duration"].min()) if "duration" in g else math.inf
        for w in windows:
            usable = complete and window_start(w) < duration
            for ax in AXES:
                col = window_column(w, ax)
                vals = ok[col].astype(float) if col in ok else pd.Series(dtype=float)
                row[f"{w}_{ax}"] = float(vals.mean()) if usable and len(vals) else math.nan
        rows.append(row)
    return pd.DataFrame(rows)


def paper_values(paper: pd.DataFrame, table: str) -> pd.DataFrame:
    """The table's RMS values: controller, noise_case, ensemble_N, axis, paper."""
    rows = paper[(paper["table"] == table) & paper["metric"].astype(str).str.startswith("rms")]
    rows = rows[rows["value"].notna()]  # a value the paper does not print (linear z)
    out = rows[["controller", "noise_case", "ensemble_N", "axis"]].copy()
    out["paper"] = rows["value"].astype(float)
    return out.reset_index(drop=True)


def value_ratios(means: pd.DataFrame, values: pd.DataFrame, window: str) -> pd.DataFrame:
    """Per (trial, paper value): ours on the window, the paper's and the ratio."""
    by_cell = {
        (t, *_key(c, k, n)): r
        for (t, c, k, n), r in zip(
            means[["trial", "controller", "noise_case", "ensemble_N"]].itertuples(False, None),
            means.to_dict("records"),
            strict=True,
        )
    }
    rows = []
    for trial in dict.fromkeys(means["trial"]):
        for v in values.itertuples(False):
            cell = by_cell.get((trial, *_key(v.controller, v.noise_case, v.ensemble_N)))
            ours = math.nan if cell is None else float(cell[f"{window}_{v.axis}"])
            rows.append(
                {
                    "trial": trial,
                    "window": window,
                    "controller": v.controller,
                    "noise_case": int(v.noise_case),
                    "ensemble_N": v.ensemble_N,
                    "axis": v.axis,
                    "paper": float(v.paper),
                    "ours": ours,
                    "ratio": ours / float(v.paper) if math.isfinite(ours) else math.nan,
                }
            )
    return pd.DataFrame(rows)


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
    rows = []
    for (trial, window), g in ratios.groupby(["trial", "window"], sort=False):
        good = reproduces(g["ratio"])
        row = {
            "trial": trial,
            "window": window,
            "distance": log_distance(g["ours"], g["paper"]),
            "values": len(g),
            "with value": int(np.isfinite(g["ratio"].astype(float)).sum()),
            "reproduce": int(good.sum()),
            "realizable": trial not in oracle_trials and trial not in oracle_runs,
        }
        for ctrl, h in g.groupby("controller", sort=False):
            row[f"reproduce {ctrl}"] = int(reproduces(h["ratio"]).sum())
            row[f"values {ctrl}"] = len(h)
        rows.append(row)
    table_scores = pd.DataFrame(rows)
    table_scores = table_scores.sort_values("distance", kind="stable").reset_index(drop=True)
    return table_scores, ratios


def closest(table_scores: pd.DataFrame, realizable: bool = False) -> dict[str, Any] | None:
    """The first finite-distance row (of the realizable ones if asked), or None."""
    s = table_scores[np.isfinite(table_scores["distance"].astype(float))]
    if realizable:
        s = s[s["realizable"]]
    return None if s.empty else s.iloc[0].to_dict()
