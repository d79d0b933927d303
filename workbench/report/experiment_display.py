"""How one experiment is shown in a report section: its display table (RMS with intervals and
the paper's value, or compute times from the timing pass), the bar chart, the sentence on what
reproduces, and the figures the experiment declares (`workbench.report.experiment_figures`). The
paper and beyond-the-paper sections both use it."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pandas as pd

from workbench.report import figures, tables, timing, timing_seeds
from workbench.report.blocks import Block, Writer, ci, fmt, para, ratio
from workbench.report.experiment_figures import declared_figures
from workbench.report.experiment_tables import TIMED_KINDS, build_table
from workbench.report.tables import part_of

# --- display tables -------------------------------------------------------------------------------


def label_columns(exp: dict[str, Any]) -> list[str]:
    return list(exp["cells"][0]["labels"]) if exp["cells"] else []


def uses_text(r: Any) -> str:
    """The flags of a cell that knew more than the paper's laws do (oracle, nominal model)."""
    text = "; uses true velocity (oracle)" if r.get("oracle", False) else ""
    if r.get("nominal_model", False):
        text += "; uses the nominal model (told the vehicle's parameters)"
    return text


def display_rms(df: pd.DataFrame, labels: list[str]) -> tuple[list[str], list[list[str]]]:
    steady = df["steady_from_s"].iloc[0] if len(df) else math.nan
    cols = [*labels, "axis", "whole-run RMS (m) [95% CI]", f"steady t>={fmt(steady)} s RMS (m)"]
    cols += ["seed range whole", "seed range steady"]
    cols += ["paper (m)", "ours/paper whole", "ours/paper steady", "runs"]
    show_fail = bool(np.nansum(df["solver_failures"].astype(float)) > 0) if len(df) else False
    if show_fail:
        cols.append("MPC solver failures")
    rows = []
    for _, r in df.iterrows():
        nov = r["no_value"]
        row = [fmt(r[c]) for c in labels] + [r["axis"]]
        row.append(nov or ci(r["whole_mean"], r["whole_lo"], r["whole_hi"]))
        row.append(nov or ci(r["steady_mean"], r["steady_lo"], r["steady_hi"]))
        row += [nov or seed_range(r, kind) for kind in ("whole", "steady")]
        row.append(fmt(r["paper"]))
        row.append(ratio(r["ratio_whole"], r["agree_whole"]))
        row.append(ratio(r["ratio_steady"], r["agree_steady"]))
        row.append(r["status"] + uses_text(r))
        if show_fail:
            row.append(fmt(r["solver_failures"]))
        rows.append(row)
    return cols, rows


def seed_range(r: Any, kind: str) -> str:
    """'[min, max]' of our seeds, saying so when the paper's value lies outside it."""
    lo, hi = (float(r.get(f"{kind}_{s}", math.nan)) for s in ("min", "max"))
    if not (math.isfinite(lo) and math.isfinite(hi)):
        return "-"
    paper = float(r["paper"])
    mark = ""
    if math.isfinite(paper):
        mark = " (paper below)" if paper < lo else (" (paper above)" if paper > hi else "")
    return f"[{fmt(lo)}, {fmt(hi)}]{mark}"


def display_run_time(df: pd.DataFrame, labels: list[str]) -> tuple[list[str], list[list[str]]]:
    cols = [*labels, "controller time per run (s) [min, max over timed runs]"]
    cols += ["thread CPU per run (s)", "run wall time (s)", "paper (s)", "ours/paper"]
    cols += ["accuracy runs"]
    rows = []
    for _, r in df.iterrows():
        nov = r["no_value"] or r["timing"]
        rows.append(
            [fmt(r[c]) for c in labels]
            + [
                nov or ci(r["compute_s"], r["compute_min_s"], r["compute_max_s"]),
                nov or fmt(r["cpu_s"]),
                nov or fmt(r["run_wall_s"]),
                fmt(r["paper"]),
                ratio(r["ratio"], None),
                r["status"],
            ]
        )
    return cols, rows


def display_step_time(df: pd.DataFrame, labels: list[str]) -> tuple[list[str], list[list[str]]]:
    cols = [*labels, "mean per decision step (us) [95% CI over timed seeds]"]
    cols += ["per simulated s, holds included (ms) [95% CI over timed seeds]"]
    cols += ["median (us)", "p95 (us)", "p99 (us)", "max (us)"]
    cols += ["CPU mean (us)", "CPU median (us)", "solver's own time (us)"]
    cols += ["hold step mean (us)", "of which holds (ms)", "timed seeds"]
    cols += ["paper (us)", "ours/paper", "solver failures"]
    cols += ["accuracy runs"]
    rows = []
    for _, r in df.iterrows():
        nov = r["no_value"] or r["timing"]
        rows.append(
            [fmt(r[c]) for c in labels]
            + [nov or timing_seeds.interval_text(r, "decision", fmt(r["wall_mean_us"]))]
            + [nov or timing_seeds.interval_text(r, "per_sim_s", fmt(r["per_sim_s_ms"]))]
            + [nov or fmt(r[f"wall_{s}_us"]) for s in ("median", "p95", "p99", "max")]
            + [nov or fmt(r["cpu_mean_us"]), nov or fmt(r["cpu_median_us"])]
            + [
                nov or timing.solver_time_text(r["solver_us"], r["solves"]),
                nov or fmt(r["hold_mean_us"]),
                nov or fmt(r["hold_per_sim_s_ms"]),
                nov or (fmt(r["decision_seeds"]) if r["decision_seeds"] else "1"),
                fmt(r["paper_us"]),
                ratio(r["ratio"], None),
                fmt(r["solver_failures"]),
                r["status"],
            ]
        )
    return cols, rows


DISPLAY = {"rms": display_rms, "run_time": display_run_time, "step_time": display_step_time}


def experiment_blocks(res: tables.Results, exp: dict[str, Any], w: Writer) -> list[Block]:
    """The generic table (and bar chart) of one experiment, plus its paper figures."""
    blocks: list[Block] = []
    labels = label_columns(exp)
    head = f"{exp['paper_ref']}. "
    if exp.get("paper_rms"):
        head += f"The paper's RMS: {exp['paper_rms']}. "
    if exp.get("note"):
        head += exp["note"]
    blocks.append(para(head))
    if exp["kind"] in TIMED_KINDS:
        blocks.append(para(timing.method_text(res)))
    numeric = build_table(res, exp)
    table = None
    if numeric is not None and exp["cells"]:  # summary first: figures, then the long table
        cols, rows = DISPLAY[exp["kind"]](numeric, labels)
        table = w.table(exp["name"], exp["title"], cols, rows, numeric)
        sentence = reproduce_sentence(numeric)
        if sentence:
            blocks.append(para(sentence))
        if exp["kind"] == "rms" and part_of(exp) != "beyond":  # beyond draws its own
            fig = figures.fig_rms_bars(numeric, labels, exp["title"])
            blocks.append(w.figure(f"{exp['name']}_rms", fig, f"{exp['title']}: mean, 95% CI"))
        if exp["kind"] == "run_time":
            fig = figures.fig_run_time(numeric, labels, exp["title"])
            blocks.append(w.figure(f"{exp['name']}_time", fig, exp["title"]))
    blocks += declared_figures(res, exp, w)
    if table is not None:
        blocks.append(table)
    return blocks


def reproduce_sentence(numeric: pd.DataFrame) -> str:
    """'k of n paper values reproduce ...' for an RMS table with paper values, else ''."""
    if "agree_whole" not in numeric or "paper" not in numeric:
        return ""
    with_paper = numeric[np.isfinite(numeric["paper"].astype(float))]
    if with_paper.empty:
        return ""
    parts = []
    for kind, what in (("whole", "whole-run"), ("steady", "steady-state")):
        good = int((with_paper[f"agree_{kind}"] == True).sum())  # noqa: E712 - object column
        r = with_paper[f"ratio_{kind}"].astype(float)
        r = r[np.isfinite(r)]
        span = f" (ours/paper {r.min():.3g}-{r.max():.3g})" if len(r) else ""
        parts.append(f"{good} of {len(with_paper)} {what} RMS values{span}")
    return (
        f"Reproduced within {tables.AGREE_LOW:g}-{tables.AGREE_HIGH:g} of the paper's: "
        + "; ".join(parts)
        + "."
    )
