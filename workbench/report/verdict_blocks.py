"""The top of a study report: the warnings computed from the runs, the verdict block (id
"verdict": one headline per metric), the forest plot (figure id "forest-plot",
figures/forest.svg), then the verdict's details (id "verdict-details": the ranking per metric
and one sentence per comparison, folded when long, and where a sweep changes the ranking) and
its numbers as a folded table (tables/study_verdict.csv)."""

from __future__ import annotations

from typing import Any

import pandas as pd

from workbench.report import verdict as vd
from workbench.report import verdict_stats as vs
from workbench.report.blocks import (
    FOLD_ROWS,
    Block,
    VerdictGroup,
    Writer,
    fmt,
    para,
    verdict_block,
    warnings_block,
)
from workbench.report.forest import fig_forest
from workbench.report.study_warnings import study_warnings
from workbench.report.tables import Results

NUMERIC = [
    "metric", "title", "scale", "scenario", "sweep_point", "controller", "baseline", "rank",
    "pairs", "estimate", "lo", "hi", "wins", "effect", "spread", "p", "p_holm", "family",
    "seeds_needed", "verdict", "sentence", "point", "scenario_index", "controller_index",
    "scenario_digest", "spec_key", "baseline_spec_key",
]  # fmt: skip


def method_text(baseline: str) -> str:
    return (
        f"Ratio = the controller's value / {baseline}'s on the same seed (common random "
        "numbers), the geometric mean over the seeds where both finished ok, with its 95 % "
        "t-interval on the log scale (a signed metric: the mean difference, linear); clear = "
        f"{vs.METHOD}. Seeds needed: the seed count at which that test (at level {vs.ALPHA:g} "
        f"/ the number of comparisons) has {vs.POWER:.0%} power if the observed mean and "
        "spread are the true ones (noncentral t). A per-axis metric is judged on one number "
        "per run: the 3-D RMS for an RMS, the largest axis for a peak or a time, the sum of "
        "the axes for an integral."
    )


def verdict_groups(table: pd.DataFrame, study: dict[str, Any]) -> list[VerdictGroup]:
    meta = study["meta"]
    many = len(meta["scenarios"]) > 1
    sweeps = bool(meta["sweeps"] or meta.get("point_labels"))
    out: list[VerdictGroup] = []
    for _metric, g in table.groupby("metric", sort=False):
        head = [*(["scenario"] if many else []), *(["sweep point"] if sweeps else [])]
        scale, better = g["scale"].iloc[0], "lower" if g["lower_is_better"].iloc[0] else "higher"
        base = meta["baseline"]
        head += ["rank", "controller", f"{scale} to {base}{_ci(g)}",
                 f"seeds {better} than {base}", "Holm-adjusted p", "verdict"]  # fmt: skip
        rows = []
        for (_pt, _sc), h in g.groupby(["point", "scenario_index"], sort=False):
            where = [*([h["scenario"].iloc[0]] if many else [])]
            where += [h["sweep_point"].iloc[0]] if sweeps else []
            rank = vd._ranks(h)
            neutral = "1" if scale == "ratio" else "0"
            base_row = [*where, str(rank[base]), base, f"{neutral} (baseline)", "", "", ""]
            entries = [(rank[base], base_row)]
            for _, r in h.iterrows():
                value = vd.estimate_text(r).removeprefix(f"{scale} ")
                row = [*where, str(int(r["rank"])), r["controller"], value]
                row += [f"{r['wins']}/{r['pairs']}", fmt(r["p_holm"], 2), r["verdict"]]
                entries.append((int(r["rank"]), row))
            rows += [row for _, row in sorted(entries, key=lambda e: e[0])]
        out.append(
            {
                "title": f"{g['title'].iloc[0]}: ranked by the paired {scale} to "
                f"{meta['baseline']} ({better} is better)",
                "columns": head,
                "rows": rows,
                "items": g["sentence"].tolist(),
            }
        )
    return out


def _ci(table: pd.DataFrame) -> str:
    """The interval's header note, only where a comparison has one (2 paired seeds or more)."""
    return " [95% CI]" if (table["pairs"] >= 2).any() else ""


def with_keys(table: pd.DataFrame, res: Results, study: dict[str, Any]) -> pd.DataFrame:
    """The run identities of each comparison (scenario digest, both spec keys), so a reader
    finds its runs in data/runs.csv."""
    from workbench.report.study_tables import study_cells

    meta = study["meta"]
    cells = {(g["point"], g["scenario"], g["controller"]): c for c, g in study_cells(res, study)}
    keys = [
        (
            cells[(p, s, k)]["scenario_digest"],
            cells[(p, s, k)]["spec_key"],
            cells[(p, s, meta["baseline_index"])]["spec_key"],
        )
        for p, s, k in zip(
            table["point"], table["scenario_index"], table["controller_index"], strict=True
        )
    ]
    digest, spec, base = zip(*keys, strict=True) if keys else ((), (), ())
    return table.assign(scenario_digest=digest, spec_key=spec, baseline_spec_key=base)


def verdict_blocks(
    res: Results, w: Writer, study: dict[str, Any], name: str = "", warn: bool = True
) -> list[Block]:
    """Warnings, verdict, forest plot and the verdict's numbers, for the top of the report.
    `name` "" is the study report's (ids "verdict" and "forest-plot", figures/forest.svg,
    tables/study_verdict.csv); another name suffixes the ids and names the files (a compare
    section's grid)."""
    meta = study["meta"]
    table = vd.verdict_table(res, study)
    blocks: list[Block] = []
    ids = {k: f"{k}-{name}" if name else k for k in ("verdict", "forest-plot")}
    figure, numbers = (f"{name}_forest", f"{name}_verdict") if name else ("forest", "study_verdict")
    warnings = study_warnings(res, study, table) if warn else []
    if warnings:
        blocks.append(warnings_block("warnings", warnings))
    if table.empty:
        blocks.append(para("No verdict: no controller ran beside the baseline on a paired seed."))
        return blocks
    blocks.append(verdict_block(ids["verdict"], vd.headline(table, study), [], [], ""))
    groups = verdict_groups(table, study)
    summary = None
    if name or sum(len(g["rows"]) for g in groups) > FOLD_ROWS:
        clear = int((table["verdict"] != "no clear difference").sum())
        summary = (
            f"Ranked against {meta['baseline']}: {len(table)} comparisons, {clear} clear "
            "(the ranking per metric and one sentence per comparison)"
        )
    method = method_text(meta["baseline"])
    lines = vd.ranking_lines(table, study)  # below the forest plot: the first screen holds both
    details = verdict_block(f"{ids['verdict']}-details", [], groups, lines, method, summary)
    ratios = table[table["scale"] == "ratio"]
    if ratios.empty:
        blocks.append(details)
        blocks.append(w.table(numbers, "Verdict numbers", *_numbers(table, res, study)))
        return blocks
    metrics = list(dict.fromkeys(ratios["metric"]))
    titles = dict(zip(ratios["metric"], ratios["title"], strict=True))
    fig = fig_forest(ratios, metrics, titles, meta["baseline"], len(meta["scenarios"]))
    caption = (
        f"Forest plot: each controller's paired ratio to {meta['baseline']} with its 95 % "
        "interval (log axis, a dashed line at 1; green: clearly better, red: clearly worse, "
        "grey: no clear difference)"
    )
    blocks.append(w.figure(figure, fig, caption, anchor=ids["forest-plot"]))
    blocks.append(details)
    blocks.append(w.table(numbers, "Verdict numbers", *_numbers(table, res, study)))
    return blocks


def _numbers(table: pd.DataFrame, res: Results, study: dict[str, Any]) -> tuple:
    """(columns, rows, numeric frame, note, fold) of the verdict's numbers table."""
    numbers = with_keys(table, res, study)[NUMERIC]
    head = ["metric", "scenario", "sweep point", "controller", f"estimate{_ci(table)}", "pairs",
            "p", "Holm-adjusted p", "seeds needed", "verdict"]  # fmt: skip
    rows = [
        [r["title"], r["scenario"], r["sweep_point"] or "-", r["controller"], vd.estimate_text(r),
         fmt(r["pairs"]), fmt(r["p"], 3), fmt(r["p_holm"], 3),
         "-" if pd.isna(r["seeds_needed"]) else str(int(r["seeds_needed"])), r["verdict"]]
        for _, r in numbers.iterrows()
    ]  # fmt: skip
    return head, rows, numbers, "", True
