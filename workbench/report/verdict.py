"""A study's verdict: for each chosen metric, every controller against the baseline on the same
scenario, sweep point and seeds, ranked by its paired ratio, with the seeds where it beat the
baseline and one sentence saying whether the difference is clear at this number of seeds.

The statistics are `workbench.report.verdict_stats` (paired ratio on the log scale, paired
t-test on the logs, Holm's correction over the comparisons of one metric, seeds needed). A
per-axis metric (rms_whole, rms_steady, max_err) is judged on one number per run: the RMS of
the 3-D position error for an RMS (sqrt of the sum of the per-axis mean squares), the largest
axis for max_err. Every metric here is lower-is-better.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pandas as pd

from workbench.report import verdict_stats as vs
from workbench.report.blocks import fmt
from workbench.report.tables import AXES, Results
from workbench.study.studyfile import METRICS

TIMED_METRICS = ("step_time",)  # from the serial timing pass (one seed): no paired verdict


def verdict_metrics(meta: dict[str, Any]) -> list[str]:
    """The chosen metrics a verdict can judge (measured on every seed)."""
    return [m for m in meta["metrics"] if m not in TIMED_METRICS and m in METRICS]


def metric_title(metric: str) -> str:
    stem, per_axis, unit, _ = METRICS[metric]
    if not per_axis:
        return f"{metric} ({unit})"
    return f"{metric} 3-D ({unit})" if stem.startswith("rms") else f"{metric} largest axis ({unit})"


def metric_values(runs: pd.DataFrame, metric: str) -> np.ndarray:
    """One number per run row for `metric` (see the module docstring)."""
    stem, per_axis, _, _ = METRICS[metric]
    if not per_axis:
        return runs[stem].to_numpy(float) if stem in runs else np.full(len(runs), math.nan)
    cols = [f"{stem}_{a}" for a in AXES]
    if not all(c in runs for c in cols):
        return np.full(len(runs), math.nan)
    x = runs[cols].to_numpy(float)
    return np.sqrt((x**2).sum(axis=1)) if stem.startswith("rms") else np.abs(x).max(axis=1)


def point_text(study: dict[str, Any], point: int) -> str:
    """The sweep point as `field = value, ...` ('' without sweeps)."""
    sweeps = study["meta"]["sweeps"]
    if not sweeps:
        return ""
    sizes = [len(s["values"]) for s in sweeps]
    idx = np.unravel_index(point, sizes)
    return ", ".join(
        f"{s['field']} = {_value(s['values'][int(i)])}" for s, i in zip(sweeps, idx, strict=True)
    )


def _value(v: Any) -> str:
    if isinstance(v, list):
        return "[" + ", ".join(map(_value, v)) + "]"
    return f"{v:g}" if isinstance(v, float) else str(v)


def pairs_frame(res: Results, study: dict[str, Any]) -> pd.DataFrame:
    """One row per (comparison, metric, seed) where both runs finished ok: grid indices,
    labels, the run ids and both values. The cells are paired by grid position (sweep point,
    scenario) and the runs by seed."""
    from workbench.report.study_tables import study_cells

    meta = study["meta"]
    cells = study_cells(res, study)
    base_k = meta["baseline_index"]
    base = {(g["point"], g["scenario"]): c for c, g in cells if g["controller"] == base_k}
    parts = []
    for cell, g in cells:
        partner = base.get((g["point"], g["scenario"]))
        if g["controller"] == base_k or partner is None:
            continue
        mine, theirs = _ok_by_seed(res, cell), _ok_by_seed(res, partner)
        seeds = [s for s in mine.index if s in theirs.index]
        if not seeds:
            continue
        for metric in verdict_metrics(meta):
            a = metric_values(mine.loc[seeds], metric)
            b = metric_values(theirs.loc[seeds], metric)
            parts.append(
                pd.DataFrame(
                    {
                        "point": g["point"],
                        "scenario": g["scenario"],
                        "controller": g["controller"],
                        "metric": metric,
                        "seed": seeds,
                        "value": a,
                        "baseline_value": b,
                        "run_id": mine.loc[seeds, "run_id"].to_numpy(object),
                        "baseline_run_id": theirs.loc[seeds, "run_id"].to_numpy(object),
                    }
                )
            )
    return pd.concat(parts, ignore_index=True) if parts else pd.DataFrame()


def _ok_by_seed(res: Results, cell: dict[str, Any]) -> pd.DataFrame:
    runs = res.cell_runs(cell)
    if not len(runs):
        return runs
    runs = runs[runs["status"] == "ok"]
    runs = runs.assign(run_id=runs.index.to_numpy(object)) if "run_id" not in runs else runs
    return runs.set_index("seed", drop=False)


def verdict_table(res: Results, study: dict[str, Any]) -> pd.DataFrame:
    """One row per comparison and metric: labels, paired ratio [95 % interval], seeds where the
    controller beat the baseline, the test, its Holm adjustment over the metric's comparisons,
    the seeds needed, the verdict word and its sentence; ranked within each (metric, sweep
    point, scenario) group by ratio, the baseline at 1 included."""
    meta = study["meta"]
    frame = pairs_frame(res, study)
    rows = []
    if len(frame):
        for (metric, point, scen, ctrl), g in frame.groupby(
            ["metric", "point", "scenario", "controller"], sort=False
        ):
            p = vs.paired(g["value"], g["baseline_value"])
            rows.append(
                {
                    "metric": metric,
                    "point": int(point),
                    "scenario_index": int(scen),
                    "controller_index": int(ctrl),
                    "scenario": meta["scenarios"][scen],
                    "sweep_point": point_text(study, int(point)),
                    "controller": meta["controllers"][ctrl],
                    "baseline": meta["baseline"],
                    "pairs": p.n,
                    "ratio": p.ratio,
                    "ratio_lo": p.lo,
                    "ratio_hi": p.hi,
                    "wins": p.wins,
                    "ties": p.ties,
                    "mean_log": p.mean_log,
                    "sd_log": p.sd_log,
                    "p": p.p,
                }
            )
    table = pd.DataFrame(rows)
    if table.empty:
        return table
    table["family"] = 0
    table["p_holm"] = math.nan
    for _, g in table.groupby("metric", sort=False):
        table.loc[g.index, "p_holm"] = vs.holm(g["p"].tolist())
        table.loc[g.index, "family"] = int(g["p"].notna().sum())
    table["seeds_needed"] = [
        vs.seeds_needed(m, s, f) if not _clear(ph) else None
        for m, s, f, ph in table[["mean_log", "sd_log", "family", "p_holm"]].itertuples(
            index=False, name=None
        )
    ]
    table["seeds_needed"] = table["seeds_needed"].astype("Int64")
    table["verdict"] = [_word(r) for _, r in table.iterrows()]
    table["sentence"] = [sentence(r, len(meta["scenarios"])) for _, r in table.iterrows()]
    table["rank"] = 0
    for _, g in table.groupby(["metric", "point", "scenario_index"], sort=False):
        order = _ranks(g)
        table.loc[g.index, "rank"] = [order[c] for c in g["controller"]]
    table["metric_order"] = table["metric"].map(meta["metrics"].index)
    keys = ["metric_order", "point", "scenario_index", "rank"]
    table = table.sort_values(keys, kind="stable").drop(columns="metric_order")
    return table.reset_index(drop=True)


def _clear(p_holm: float) -> bool:
    return bool(math.isfinite(p_holm) and p_holm < vs.ALPHA)


def _word(r: pd.Series) -> str:
    if not _clear(r["p_holm"]):
        return "no clear difference"
    return "clearly lower" if r["mean_log"] < 0 else "clearly higher"


def _ranks(group: pd.DataFrame) -> dict[str, int]:
    """Rank 1 = lowest ratio; the baseline (ratio 1) takes its place among them, first among
    equals (a controller must beat it to rank above it)."""
    base = group["baseline"].iloc[0]
    ratios = {base: 1.0}
    ratios.update(zip(group["controller"], group["ratio"], strict=True))
    order = sorted(ratios, key=lambda c: (not math.isfinite(ratios[c]), ratios[c], c != base))
    return {c: i + 1 for i, c in enumerate(order)}


def ranking(group: pd.DataFrame) -> list[str]:
    """Controller labels from best to worst (baseline included) in one group of the table."""
    ranks = _ranks(group)
    return sorted(ranks, key=ranks.get)


def where_text(r: pd.Series, n_scenarios: int) -> str:
    parts = [f"on {r['scenario']}"] if n_scenarios > 1 else []
    if r["sweep_point"]:
        parts.append(f"at {r['sweep_point']}")
    return (" " + " ".join(parts)) if parts else ""


def ratio_text(r: pd.Series) -> str:
    if not math.isfinite(r["ratio"]):
        return "-"
    if not (math.isfinite(r["ratio_lo"]) and math.isfinite(r["ratio_hi"])):
        return f"{r['ratio']:.3g}"
    return f"{r['ratio']:.3g} [{r['ratio_lo']:.3g}, {r['ratio_hi']:.3g}]"


def sentence(r: pd.Series, n_scenarios: int = 1) -> str:
    """One comparison in words: the ratio, the seeds it won, and whether it is clear."""
    where = where_text(r, n_scenarios)
    who = f"{r['controller']} vs {r['baseline']}, {metric_title(r['metric'])}{where}"
    n = int(r["pairs"])
    if n == 0:
        return f"{who}: no seed where both finished ok with a positive value; nothing to compare."
    won = f"lower on {r['wins']} of {n} seeds"
    head = f"{who}: ratio {ratio_text(r)}, {won}"
    if n < 2:
        return f"{head}; one paired seed gives no spread: run at least 5 seeds for a test."
    test = f"Holm-adjusted p = {fmt(r['p_holm'], 2)} over {r['family']} comparisons"
    if _clear(r["p_holm"]):
        side = "lower" if r["mean_log"] < 0 else "higher"
        return f"{head}; clearly {side} at {n} seeds ({test})."
    if r["sd_log"] == 0 and r["mean_log"] == 0:
        return f"{head}; no clear difference: identical on every seed ({test})."
    need = r["seeds_needed"]
    if pd.isna(need):
        more = "the observed effect gives no estimate of the seeds needed"
    elif need > vs.MAX_SEEDS_NEEDED:
        more = f"more than {vs.MAX_SEEDS_NEEDED} seeds would be needed: a negligible difference"
    else:
        more = (
            f"a difference of this size would need about {int(need)} seeds ({vs.POWER:.0%} power)"
        )
    return f"{head}; no clear difference at {n} seeds ({test}); {more}."


def ranking_lines(table: pd.DataFrame, study: dict[str, Any]) -> list[str]:
    """Per metric and scenario: the ranking at the first sweep point and every point where it
    changes (by the point estimates of the ratios); [] without sweeps."""
    meta = study["meta"]
    if not meta["sweeps"] or table.empty:
        return []
    out = []
    for (metric, scen), g in table.groupby(["metric", "scenario_index"], sort=False):
        orders = [(pt, ranking(h)) for pt, h in g.groupby("point", sort=True)]
        changes = [
            (pt, order) for i, (pt, order) in enumerate(orders) if i and order != orders[i - 1][1]
        ]
        where = f" on {meta['scenarios'][scen]}" if len(meta["scenarios"]) > 1 else ""
        first = f"{metric_title(metric)}{where}: ranking {' < '.join(orders[0][1])} at " + (
            point_text(study, orders[0][0])
        )
        if not changes:
            out.append(f"{first}, the same at every sweep point.")
            continue
        steps = "; ".join(f"at {point_text(study, pt)}: {' < '.join(o)}" for pt, o in changes)
        out.append(f"{first}; it changes {steps}.")
    return out
