"""The report's audit blocks: the paper's yardsticks in the summary, the verdict under each
reading, the steady-window sensitivity, and the section on what the paper itself does not
settle. Used by the paper renderer (`workbench.report.sections.paper`)."""

from __future__ import annotations

from typing import Any

import numpy as np

from workbench.report import reading_effects, reading_verdicts, unsettled, yardsticks
from workbench.report.blocks import (
    Block,
    Section,
    Writer,
    bullet_list,
    ci,
    fmt,
    heading,
    para,
    section,
)
from workbench.report.tables import AGREE_HIGH, AGREE_LOW, Results
from workbench.sim.metrics import WINDOW_STARTS

WHERE = {"inside": "inside", "below": "below our min", "above": "above our max", "": "-"}


def yardstick_blocks(res: Results, w: Writer) -> list[Block]:
    """The distinct paper values on the paper's windows, counted per controller."""
    points = yardsticks.compare(res)
    if points.empty:
        return []
    blocks: list[Block] = [para(yardsticks.headline(points))]
    counts = yardsticks.counts(points)
    cols = list(counts.columns)
    rows = [[fmt(v) for v in r] for r in counts.itertuples(False)]
    blocks.append(
        w.table(
            "yardsticks",
            "What reproduces: each distinct paper RMS value once, on the paper's window",
            ["controller", *cols[1:]],
            rows,
            counts,
            fold=False,
        )
    )
    cols = ["table", "controller", "case", "axis", "window", "paper (m)"]
    cols += ["ours: mean [95% CI of the mean]", "ours: seed range [min, max]", "paper vs range"]
    cols += ["ours/paper", "seeds"]
    rows = [
        [
            r["tables"],
            r["group"],
            fmt(r["noise_case"]),
            r["axis"],
            r["window"],
            fmt(r["paper"]),
            ci(r["mean"], r["lo"], r["hi"]),
            f"[{fmt(r['min'])}, {fmt(r['max'])}]" if r["seeds"] else "-",
            WHERE[r["where"]],
            fmt(r["ratio"], 3),
            fmt(r["seeds"]),
        ]
        for _, r in points.iterrows()
    ]
    blocks.append(
        w.table(
            "yardstick_values",
            "Every distinct paper RMS value against our mean and our per-seed range",
            cols,
            rows,
            points,
        )
    )
    blocks += reading_verdict_blocks(res, w)
    return blocks


def reading_verdict_blocks(res: Results, w: Writer) -> list[Block]:
    """For each controller, under which reading combination its paper values come closest."""
    points = reading_verdicts.reading_points(res)
    summary = reading_verdicts.reading_summary(points)
    best = reading_verdicts.closest(summary)
    if best.empty:
        return []
    blocks: list[Block] = [
        para(
            "The verdict depends on readings the paper leaves open. Each controller's paper "
            "values under every reading combination the report ran (the typical factor is "
            "10^median |log10(ours/paper)| over the values, on the paper's windows; "
            "'realizable' means no run used the simulator's true state):"
        ),
        bullet_list(reading_verdicts.sentences(best)),
    ]
    cols = ["controller", "readings (as the tables, except)", "values", "reproduce"]
    cols += ["inside seed range"]
    cols += ["below our minimum", "typical factor", "realizable"]
    rows = [
        [
            r["group"],
            r["change"],
            f"{r['paper values']}/{r['of']}",
            fmt(r["reproduce"]),
            fmt(r["inside seed range"]),
            fmt(r["below our minimum"]),
            fmt(r["typical factor"], 3),
            "yes" if r["realizable"] else "no (uses the true state)",
        ]
        for _, r in summary.iterrows()
    ]
    blocks.append(
        w.table("reading_verdicts", "The paper's values under each reading", cols, rows, summary)
    )
    scaling = reading_effects.ensemble_sentence(reading_effects.ensemble_scaling(res))
    if scaling:
        blocks.append(para(scaling))
    positions = reading_effects.position_summary(res, points)
    sentences = reading_effects.position_sentences(positions) if len(positions) else []
    if sentences:
        blocks.append(
            para(
                "The conclusion under each position reading (every other reading as in the "
                "tables; 'measured' is an ideal position sensor):"
            )
        )
        blocks.append(bullet_list(sentences))
        blocks.append(
            w.table(
                "position_verdicts",
                "The conclusion under each position reading",
                list(positions.columns),
                [[fmt(v, 3) for v in r] for r in positions.itertuples(False)],
                positions,
            )
        )
    return blocks


def closer_blocks(res: Results, exp: dict[str, Any]) -> list[Block]:
    """Which cells of a reading experiment come closer to the paper than the tables' own."""
    if exp.get("kind") != "rms" or not exp.get("verdict", True):
        return []
    text = reading_effects.closer_sentence(reading_effects.closer_cells(res, exp))
    return [para(text)] if text else []


def window_blocks(res: Results, w: Writer) -> list[Block]:
    """How the verdict moves with the start of the RMS window."""
    starts = (0.0, *sorted({*WINDOW_STARTS, *_steady_starts(res)}))
    table = yardsticks.sensitivity(res, starts)
    if table.empty:
        return []
    blocks = [
        heading("The steady window's start", "window_start"),
        para(
            "The paper states 'steady state' (Tables 3 and 7) without a start; "
            f"{_steady_text(res)} is our choice. Every distinct paper RMS value compared with "
            "our RMS over t >= start (the same runs, the same cells as the yardsticks above): "
            f"how many reproduce (mean within {AGREE_LOW:g}-{AGREE_HIGH:g}) and how many lie "
            "inside our seed range, per start."
        ),
    ]
    blocks += [para(s) for s in window_sentences(table)]
    cols = ["window", "controller", *list(table.columns[2:])]
    rows = [[fmt(v) for v in r] for r in table.itertuples(False)]
    blocks.append(
        w.table("window_start", "The verdict against the window's start", cols, rows, table)
    )
    return blocks


def window_sentences(table: Any) -> list[str]:
    """Per controller: the span of 'inside our seed range' over the window starts."""
    out = []
    for group, g in table.groupby("group", sort=False):
        inside = g["inside seed range"].astype(int)
        good = g["reproduce"].astype(int)
        n = int(g["paper values"].iloc[0])
        if inside.min() == inside.max():
            text = f"{group}: {inside.min()} of {n} inside our seed range at every start"
        else:
            lo, hi = g.loc[inside.idxmin(), "window"], g.loc[inside.idxmax(), "window"]
            text = (
                f"{group}: {inside.min()}-{inside.max()} of {n} inside our seed range (fewest "
                f"at {lo}, most at {hi})"
            )
        span = f"{good.min()}" if good.min() == good.max() else f"{good.min()}-{good.max()}"
        out.append(f"{text}; {span} reproduce.")
    return out


def _steady_starts(res: Results) -> set[float]:
    return {
        float(c["steady_start"])
        for e in res.experiments("paper")
        for c in e["cells"]
        if np.isfinite(float(c.get("steady_start", np.nan)))
    }


def _steady_text(res: Results) -> str:
    starts = sorted(_steady_starts(res))
    return "t >= " + " / ".join(f"{s:g}" for s in starts) + " s" if starts else "the window"


def unsettled_section(res: Results, w: Writer) -> Section:
    """'What the paper itself does not settle': its inconsistencies from its own numbers."""
    items = unsettled.items(res.paper)
    blocks: list[Block] = [
        para(
            "Computed from the paper's own numbers (workbench/data/paper_tables.csv and "
            "paper_parameters.csv), not from our runs; each with the section, equation or "
            "table it rests on. They bound what any reproduction can settle."
        )
    ]
    cols = ["what", "where in the paper", "the paper's numbers give", "what it means here"]
    rows = [[i["topic"], i["where"], i["computed"], i["meaning"]] for i in items]
    blocks.append(
        w.table("unsettled", "What the paper itself does not settle", cols, rows, None, fold=False)
    )
    loops = unsettled.loop_table(unsettled.paper_parameters())
    cols = ["T (s)", "axis", "T Kd", "stable below", "dominant root", "stable"]
    rows = [
        [
            fmt(r["T"]),
            r["axis"],
            fmt(r["T_Kd"], 3),
            fmt(r["bound"], 4),
            fmt(r["dominant_root"], 4),
            "yes" if r["stable"] else "no",
        ]
        for _, r in loops.iterrows()
    ]
    blocks.append(
        w.table(
            "unsettled_loop",
            "The error loop of the acceleration-level reading at Figure 5's sampling times",
            cols,
            rows,
            loops,
        )
    )
    evidence = fig5_evidence(res)
    if evidence:
        blocks.append(para(evidence))
    return section("unsettled", "What the paper itself does not settle", blocks)


def fig5_evidence(res: Results) -> str:
    """What our Figure 5 runs did at each T (diverged or not), if they ran."""
    exp = res.experiment("fig5")
    if exp is None:
        return ""
    parts = []
    for cell in exp["cells"]:
        runs = res.cell_runs(cell)
        if not len(runs):
            continue
        div = runs[runs["status"] == "diverged"]
        parts.append(f"T = {fmt(cell['labels'].get('T'))} s: {len(div)} of {len(runs)} diverged")
    if not parts:
        return ""
    return "Our Figure 5 runs (EnKF-TDE, case 1): " + "; ".join(parts) + "."
