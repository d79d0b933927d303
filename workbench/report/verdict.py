"""A study's verdict: for each chosen metric, every controller against the baseline on the same
scenario, sweep point and seeds, ranked by its paired comparison, with the seeds where it beat
the baseline and one sentence saying whether the difference is clear at this number of seeds.

The comparison is `workbench.report.intervals.paired` (the method of every report): for a
positive metric the geometric mean of the per-seed ratios with its 95 % interval on the log
scale, for a signed one the mean difference (linear), each with the paired t-test's p-value.
`workbench.report.verdict_stats` adds Holm's correction over the comparisons of one metric and
the seeds a difference would need. The values are the study's (`study_tables.study_data`:
row, derived and trace metrics, a researcher's included). A per-axis metric is judged on one
number per run: the 3-D RMS for an RMS (sqrt of the sum of the per-axis mean squares, exact),
the largest axis for a peak or a time (max_err, settling times, overshoot), the sum over the
axes for an integral or any other (iae, ise, itae, a researcher's).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pandas as pd

from workbench.report import intervals
from workbench.report import verdict_stats as vs
from workbench.report.blocks import fmt
from workbench.report.tables import Results
from workbench.study import metric_registry

LARGEST_AXIS = ("max_err", "overshoot")  # and every settling time (settling_time*)


def combine(metric: metric_registry.Metric) -> str:
    """How a metric's values become one number per run: "one", "3d", "max" or "sum"."""
    if not metric.per_axis:
        return "one"
    if metric.name in ("rms_whole", "rms_steady"):
        return "3d"
    if metric.name in LARGEST_AXIS or metric.name.startswith("settling_time"):
        return "max"
    return "sum"


def metric_title(metric: metric_registry.Metric) -> str:
    how = {"one": "", "3d": " 3-D", "max": " largest axis", "sum": " sum of axes"}
    unit = f" ({metric.unit})" if metric.unit else ""
    return f"{metric.name}{how[combine(metric)]}{unit}"


def metric_values(runs: pd.DataFrame, metric: metric_registry.Metric) -> np.ndarray:
    """One number per run row for `metric` (see the module docstring)."""
    cols = metric.columns()
    if not len(runs) or not all(c in runs for c in cols):
        return np.full(len(runs), math.nan)
    x = runs[cols].to_numpy(float)
    how = combine(metric)
    if how == "one":
        return x[:, 0]
    if how == "3d":
        return np.sqrt((x**2).sum(axis=1))
    if how == "max":
        return x.max(axis=1) if not metric.positive else np.abs(x).max(axis=1)
    return x.sum(axis=1)


def verdict_metrics(res: Results, study: dict[str, Any]) -> list[metric_registry.Metric]:
    """The chosen metrics a verdict can judge: measured on every seed (not the timing pass)."""
    from workbench.report.study_tables import study_data

    metrics = [m for m in study_data(res, study).metrics if m.source != "timing"]
    names = {m.name for m in metrics}
    # a per-axis RMS is judged in 3-D: the same number as its rms_*_3d, once when both are in
    return [m for m in metrics if not (combine(m) == "3d" and f"{m.name}_3d" in names)]


def point_text(study: dict[str, Any], point: int) -> str:
    """The sweep point as `field = value, ...` ('' without sweeps), or its given label
    (`meta.point_labels`, a grid that is not a product of sweeps)."""
    given = study["meta"].get("point_labels")
    if given is not None:
        return given[point]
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
    """One row per (comparison, metric, seed) where both runs finished ok: grid indices, the
    run ids and both values. The cells are paired by grid position (sweep point, scenario) and
    the runs by seed."""
    from workbench.report.study_tables import study_cells, study_data

    meta = study["meta"]
    grid = [g for _, g in study_cells(res, study)]
    runs = study_data(res, study).runs
    if not len(runs):
        return pd.DataFrame()
    base_k = meta["baseline_index"]
    base = {(g["point"], g["scenario"]): i for i, g in enumerate(grid) if g["controller"] == base_k}
    pairs = [
        (i, g, base[(g["point"], g["scenario"])])
        for i, g in enumerate(grid)
        if g["controller"] != base_k and (g["point"], g["scenario"]) in base
    ]
    if not pairs:
        return pd.DataFrame()
    # each cell's ok runs, the first of each seed, in seed order: positions into one frame
    ok = runs[runs["status"] == "ok"].drop_duplicates(["cell", "seed"])
    cell_of, seed_of = ok["cell"].to_numpy(int), ok["seed"].to_numpy()
    rows_of: dict[int, dict[Any, int]] = {}
    for pos, (k, seed) in enumerate(zip(cell_of.tolist(), seed_of.tolist(), strict=True)):
        rows_of.setdefault(k, {})[seed] = pos
    metrics = verdict_metrics(res, study)
    values = {m.name: metric_values(ok, m) for m in metrics}
    ids = ok["run_id"].to_numpy(object)
    cols: dict[str, list[Any]] = {c: [] for c in PAIR_COLUMNS}
    for i, g, j in pairs:
        mine, theirs = rows_of.get(i), rows_of.get(j)
        if mine is None or theirs is None:
            continue
        at = np.array([p for s, p in mine.items() if s in theirs], dtype=int)
        if not len(at):
            continue
        at_base = np.array([theirs[s] for s in seed_of[at].tolist()], dtype=int)
        for m in metrics:
            n = len(at)
            cols["metric"].append(np.full(n, m.name, dtype=object))
            cols["point"].append(np.full(n, g["point"], dtype=np.int64))
            cols["scenario"].append(np.full(n, g["scenario"], dtype=np.int64))
            cols["controller"].append(np.full(n, g["controller"], dtype=np.int64))
            cols["seed"].append(seed_of[at])
            cols["value"].append(values[m.name][at])
            cols["baseline_value"].append(values[m.name][at_base])
            cols["run_id"].append(ids[at])
            cols["baseline_run_id"].append(ids[at_base])
    if not cols["metric"]:
        return pd.DataFrame()
    return pd.DataFrame({c: np.concatenate(v) for c, v in cols.items()})


PAIR_COLUMNS = ("metric", "point", "scenario", "controller", "seed", "value", "baseline_value",
                "run_id", "baseline_run_id")  # fmt: skip


def effect(a: Any, b: Any, positive: bool) -> tuple[float, float]:
    """(mean, sd) of the per-seed log ratios (positive metric) or differences: the effect and
    spread the power estimate uses, over the pairs `intervals.paired` uses."""
    x, y = np.asarray(a, float), np.asarray(b, float)
    keep = np.isfinite(x) & np.isfinite(y)
    if positive:
        keep &= (x > 0) & (y > 0)
        d = np.log(x[keep]) - np.log(y[keep])
    else:
        d = x[keep] - y[keep]
    if len(d) < 2:
        return (float(d.mean()) if len(d) else math.nan), math.nan
    return float(d.mean()), float(d.std(ddof=1))


def verdict_table(res: Results, study: dict[str, Any]) -> pd.DataFrame:
    """One row per comparison and metric: labels, the paired estimate (`scale` "ratio" or
    "difference") with its 95 % interval, the seeds where the controller beat the baseline,
    the test, its Holm adjustment over the metric's comparisons, the seeds needed, the verdict
    word and its sentence; ranked within each (metric, sweep point, scenario) group, the
    baseline (ratio 1, difference 0) included."""
    meta = study["meta"]
    frame = pairs_frame(res, study)
    metrics = {m.name: m for m in verdict_metrics(res, study)}
    rows = []
    if len(frame):
        for (name, point, scen, ctrl), g in frame.groupby(
            ["metric", "point", "scenario", "controller"], sort=False
        ):
            m = metrics[name]
            a, b = g["value"].to_numpy(float), g["baseline_value"].to_numpy(float)
            p = intervals.paired(a, b, m.positive, m.lower_is_better)
            mean, sd = effect(a, b, m.positive)
            rows.append(
                {
                    "metric": name,
                    "title": metric_title(m),
                    "scale": "ratio" if m.positive else "difference",
                    "lower_is_better": m.lower_is_better,
                    "point": int(point),
                    "scenario_index": int(scen),
                    "controller_index": int(ctrl),
                    "scenario": meta["scenarios"][scen],
                    "sweep_point": point_text(study, int(point)),
                    "controller": meta["controllers"][ctrl],
                    "baseline": meta["baseline"],
                    "pairs": p.n,
                    "estimate": p.estimate,
                    "lo": p.lo,
                    "hi": p.hi,
                    "wins": p.n_better,
                    "effect": mean,
                    "spread": sd,
                    "p": p.p_value,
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
        None if _clear(ph) else vs.seeds_needed(m, s, f)
        for m, s, f, ph in table[["effect", "spread", "family", "p_holm"]].itertuples(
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
    table["metric_order"] = table["metric"].map(list(metrics).index)
    keys = ["metric_order", "point", "scenario_index", "rank"]
    table = table.sort_values(keys, kind="stable").drop(columns="metric_order")
    return table.reset_index(drop=True)


def _clear(p_holm: float) -> bool:
    return bool(math.isfinite(p_holm) and p_holm < vs.ALPHA)


def _word(r: pd.Series) -> str:
    if not _clear(r["p_holm"]):
        return "no clear difference"
    return "clearly lower" if r["effect"] < 0 else "clearly higher"


def _ranks(group: pd.DataFrame) -> dict[str, int]:
    """Rank 1 = best (lowest estimate, or highest for a higher-is-better metric); the baseline
    (ratio 1, difference 0) takes its place among them, first among equals (a controller must
    beat it to rank above it)."""
    base = group["baseline"].iloc[0]
    first = group.iloc[0]
    sign = 1.0 if first["lower_is_better"] else -1.0
    neutral = 1.0 if first["scale"] == "ratio" else 0.0
    values = {base: neutral}
    values.update(zip(group["controller"], group["estimate"], strict=True))

    def key(c: str) -> tuple[bool, float, bool]:
        v = values[c]
        return (not math.isfinite(v), sign * v if math.isfinite(v) else 0.0, c != base)

    order = sorted(values, key=key)
    return {c: i + 1 for i, c in enumerate(order)}


def ranking(group: pd.DataFrame) -> list[str]:
    """Controller labels from best to worst (baseline included) in one group of the table."""
    ranks = _ranks(group)
    return sorted(ranks, key=ranks.__getitem__)


def where_text(r: pd.Series, n_scenarios: int) -> str:
    parts = [f"on {r['scenario']}"] if n_scenarios > 1 else []
    if r["sweep_point"]:
        parts.append(f"at {r['sweep_point']}")
    return (" " + " ".join(parts)) if parts else ""


def estimate_text(r: pd.Series) -> str:
    """`ratio 0.9 [0.85, 0.95]` or `difference -0.01 [-0.02, 0]`."""
    if not math.isfinite(r["estimate"]):
        return f"{r['scale']} -"
    if not (math.isfinite(r["lo"]) and math.isfinite(r["hi"])):
        return f"{r['scale']} {r['estimate']:.3g}"
    return f"{r['scale']} {r['estimate']:.3g} [{r['lo']:.3g}, {r['hi']:.3g}]"


def sentence(r: pd.Series, n_scenarios: int = 1) -> str:
    """One comparison in words: the estimate, the seeds it won, and whether it is clear."""
    where = where_text(r, n_scenarios)
    who = f"{r['controller']} vs {r['baseline']}, {r['title']}{where}"
    n = int(r["pairs"])
    if n == 0:
        return f"{who}: no seed where both finished ok with a value; nothing to compare."
    side = "lower" if r["lower_is_better"] else "higher"
    head = f"{who}: {estimate_text(r)}, {side} on {r['wins']} of {n} seeds"
    if n < 2:
        return (
            f"{head}; one paired seed gives no spread and no test (a noise-free run needs no "
            "more; otherwise run at least 5 seeds)."
        )
    test = f"Holm-adjusted p = {fmt(r['p_holm'], 2)} over {r['family']} comparisons"
    if _clear(r["p_holm"]):
        return f"{head}; {r['verdict']} at {n} seeds ({test})."
    if r["spread"] == 0 and r["effect"] == 0:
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


def headline(table: pd.DataFrame, study: dict[str, Any]) -> list[str]:
    """One line per metric: with one comparison group, each controller's estimate and verdict
    from best to worst; with several (scenarios, sweep points), per controller how many groups
    it is clearly better, clearly worse or not clearly different in."""
    base = study["meta"]["baseline"]
    out = []
    for _metric, g in table.groupby("metric", sort=False):
        first = g.iloc[0]
        better = "lower" if first["lower_is_better"] else "higher"
        worse = "higher" if first["lower_is_better"] else "lower"
        n_groups = g.groupby(["point", "scenario_index"]).ngroups
        if n_groups == 1:
            each = "; ".join(
                f"{r['controller']} {estimate_text(r).removeprefix(r['scale'] + ' ')} "
                f"({r['verdict']})"
                for _, r in g.sort_values("rank").iterrows()
            )
            scale = f"{first['scale']} to {base} ({better} is better)"
            out.append(f"{first['title']}, {scale}: {each}.")
            continue
        parts = []
        for ctrl, h in g.groupby("controller", sort=False):
            won = int((h["verdict"] == f"clearly {better}").sum())
            lost = int((h["verdict"] == f"clearly {worse}").sum())
            parts.append(f"{ctrl} clearly better in {won}, clearly worse in {lost} of {len(h)}")
        out.append(
            f"{first['title']} against {base}, over {n_groups} scenario x sweep points: "
            + "; ".join(parts)
            + "."
        )
    return out


def ranking_lines(table: pd.DataFrame, study: dict[str, Any]) -> list[str]:
    """Per metric and scenario: the ranking at the first sweep point and every point where it
    changes (by the point estimates); [] without sweeps."""
    meta = study["meta"]
    if not (meta["sweeps"] or meta.get("point_labels")) or table.empty:
        return []
    out = []
    for (_metric, scen), g in table.groupby(["metric", "scenario_index"], sort=False):
        orders = [(pt, ranking(h)) for pt, h in g.groupby("point", sort=True)]
        changes = [
            (pt, order) for i, (pt, order) in enumerate(orders) if i and order != orders[i - 1][1]
        ]
        where = f" on {meta['scenarios'][scen]}" if len(meta["scenarios"]) > 1 else ""
        first = f"{g['title'].iloc[0]}{where}: ranking {' < '.join(orders[0][1])} at " + (
            point_text(study, orders[0][0])
        )
        if not changes:
            out.append(f"{first}, the same at every sweep point.")
            continue
        steps = "; ".join(f"at {point_text(study, pt)}: {' < '.join(o)}" for pt, o in changes)
        out.append(f"{first}; it changes {steps}.")
    return out
