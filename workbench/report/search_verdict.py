"""The answer of a search at the top of its report, like a grid study's verdict (block id
"verdict", figure id "forest-plot"): for a tune, each tuned controller against its own default
options on the held-out seeds, the paired ratio tuned / default with its 95 % interval on the
log scale and the paired t-test on the log ratios with Holm's correction over the controllers
(the statistics of every report, `workbench.report.intervals`), ranked, with its forest plot;
for a stress, the worst case found against the bound (no baseline to compare with, so no
forest plot)."""

from __future__ import annotations

import math
from typing import Any

import pandas as pd

from workbench.report import search_tables
from workbench.report import verdict_stats as vs
from workbench.report.blocks import Block, Writer, fmt, verdict_block
from workbench.report.forest import fig_forest
from workbench.study.search.space import describe

DEFAULT = "default options"  # the baseline of a tune's verdict: each controller's own defaults


def tune_table(res: Any, study: dict[str, Any]) -> pd.DataFrame:
    """One row per tuned controller, in the verdict table's shape (workbench.report.verdict):
    the held-out ratio tuned / default, its interval, the seeds it won, the Holm-adjusted
    p-value of the paired t-test on the log ratios and the verdict word; best first."""
    meta = study["meta"]
    objective = search_tables.objective_of(meta)
    lower = not objective.maximize
    rows = []
    for k, c in enumerate(meta.get("controllers", [])):
        tuned, default = c.get(search_tables.PHASE_TUNED), c.get(search_tables.PHASE_DEFAULT)
        if not (tuned and default):
            continue
        a = search_tables.seed_scores(res, meta, tuned)
        b = search_tables.seed_scores(res, meta, default)
        _, r = search_tables.paired(a, b, lower)
        rows.append(
            {"metric": "objective", "title": meta["search"]["objective"]["label"],
             "scale": "ratio", "lower_is_better": lower, "point": 0, "scenario_index": 0,
             "controller_index": k, "scenario": "", "sweep_point": "",
             "controller": c["controller"], "baseline": DEFAULT, "pairs": r.n,
             "estimate": r.estimate, "lo": r.lo, "hi": r.hi, "wins": r.n_better,
             "p": r.p_value}
        )  # fmt: skip
    table = pd.DataFrame(rows)
    if table.empty:
        return table
    table["p_holm"] = vs.holm(table["p"].tolist())
    table["verdict"] = [
        "no clear difference"
        if not (math.isfinite(p) and p < vs.ALPHA)
        else ("clearly lower" if est < 1 else "clearly higher")
        for p, est in zip(table["p_holm"], table["estimate"], strict=True)
    ]
    sign = 1.0 if lower else -1.0
    key = table["estimate"].map(lambda v: sign * v if math.isfinite(v) else math.inf)
    return table.assign(_key=key).sort_values("_key", kind="stable").drop(columns="_key")


def _estimate(r: pd.Series) -> str:
    if not math.isfinite(r["estimate"]):
        return "-"
    if math.isfinite(r["lo"]) and math.isfinite(r["hi"]):
        return f"{r['estimate']:.3g} [{r['lo']:.3g}, {r['hi']:.3g}]"
    return f"{r['estimate']:.3g}"


def tune_verdict(res: Any, w: Writer, study: dict[str, Any]) -> list[Block]:
    """The tune's verdict block and its forest plot ([] before any held-out run)."""
    table = tune_table(res, study)
    if table.empty:
        return []
    label = table["title"].iloc[0]
    better = "lower" if table["lower_is_better"].iloc[0] else "higher"
    n = int(table["pairs"].max())
    each = "; ".join(
        f"{r['controller']} {_estimate(r)} ({r['verdict']}, {better} on {r['wins']} of "
        f"{r['pairs']} seeds)"
        for _, r in table.iterrows()
    )
    headline = [
        f"{label}, tuned / {DEFAULT} on the {n} held-out seeds ({better} is better): {each}.",
        f"Clear = {vs.METHOD.replace('of each metric', 'of the controllers')}.",
    ]
    blocks: list[Block] = [verdict_block("verdict", headline, [], [], "")]
    finite = table[table["estimate"].map(math.isfinite)]
    if len(finite):
        fig = fig_forest(finite, ["objective"], {"objective": label}, DEFAULT, 1)
        caption = (
            f"Forest plot: each tuned controller's paired ratio to its {DEFAULT} on the "
            "held-out seeds with its 95 % interval (log axis, a dashed line at 1; green: "
            "clearly better, red: clearly worse, grey: no clear difference)"
        )
        blocks.append(w.figure("forest", fig, caption, anchor="forest-plot"))
    return blocks


def stress_verdict(study: dict[str, Any]) -> list[Block]:
    """The stress's answer in one line: the worst case found and the bound."""
    meta = study["meta"]
    worst = meta.get("worst")
    if worst is None:
        return [verdict_block("verdict", ["No trial finished: no worst case."], [], [], "")]
    bound = meta.get("bound")
    if bound is None:
        against = "no bound was given"
    elif meta["falsified"]:
        against = f"the bound {fmt(bound)} is FALSIFIED"
    else:
        against = f"within the bound {fmt(bound)}: no trial falsified it"
    line = (
        f"{meta['controller']}, worst {meta['search']['objective']['label']} found: "
        f"{fmt(meta['worst_value'])} at {describe(worst['point'])}, seed {worst['seed']} "
        f"({against}; trial {worst['trial']} of {meta['search']['trials']})."
    )
    return [verdict_block("verdict", [line], [], [], "")]
