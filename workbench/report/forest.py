"""The forest plot of a verdict table: one row per controller x scenario x sweep point, its
paired ratio to the baseline with the 95 % interval on a log axis and a line at 1; one panel
per metric, the rows shared. The figure is sized to its rows and its longest label (labels
wrapped), so no text is clipped whatever the number of rows."""

from __future__ import annotations

import math
import textwrap
from typing import Any

import matplotlib.ticker
import pandas as pd
from matplotlib.figure import Figure

from workbench.report.figures import new_figure

WRAP = 38  # characters per label line
CHAR_IN = 0.068  # width of a character at the figures' 8-pt font, generous (inches)
LINE_IN = 0.16  # height of one label line (inches)
PANEL_IN = 3.0
FONT = 8  # every text of the figure, in points (CHAR_IN is measured for it)
BETTER, WORSE, OTHER = "tab:green", "tab:red", "0.35"  # clearly better, clearly worse, unclear


def row_label(r: pd.Series, n_scenarios: int) -> str:
    parts = [str(r["controller"])]
    if n_scenarios > 1:
        parts.append(str(r["scenario"]))
    if r["sweep_point"]:
        parts.append(str(r["sweep_point"]))
    lines: list[str] = []
    for part in (piece for p in parts for piece in textwrap.wrap(p, WRAP)):
        if lines and len(lines[-1]) + 2 + len(part) <= WRAP:
            lines[-1] += f", {part}"  # pack whole parts on a line, wrap only a long one
        else:
            lines.append(part)
    return "\n".join(lines) or "?"


def fig_forest(table: pd.DataFrame, metrics: list[str], titles: dict[str, str],
               baseline: str, n_scenarios: int) -> Figure:  # fmt: skip
    """`table`: a verdict table (workbench.report.verdict.verdict_table); `metrics`: those of
    its metrics on the ratio scale (a signed metric's difference has no log axis)."""
    first = table[table["metric"] == metrics[0]].sort_values(
        ["point", "scenario_index", "controller_index"], kind="stable"
    )
    index = ["point", "scenario_index", "controller_index"]
    keys = list(first[index].itertuples(index=False, name=None))
    labels = [row_label(r, n_scenarios) for _, r in first.iterrows()]
    lines = [lab.count("\n") + 1 for lab in labels]
    height_rows = sum(max(1.6, n + 0.6) for n in lines) * LINE_IN
    left = 0.25 + CHAR_IN * max((len(s) for lab in labels for s in lab.split("\n")), default=4)
    top_in, bottom_in, right_in, gap_in = 0.35, 0.55, 0.25, 0.35
    width = left + len(metrics) * PANEL_IN + (len(metrics) - 1) * gap_in + right_in
    height = height_rows + top_in + bottom_in
    fig = new_figure(
        width,
        height,
        left=left / width,
        right=1 - right_in / width,
        top=1 - top_in / height,
        bottom=bottom_in / height,
        wspace=gap_in / PANEL_IN,
    )
    y = _positions(lines)
    for i, metric in enumerate(metrics):
        ax = fig.add_subplot(1, len(metrics), i + 1)
        rows = table[table["metric"] == metric].set_index(
            ["point", "scenario_index", "controller_index"]
        )
        values = [rows.loc[k] if k in rows.index else None for k in keys]
        bounds = [1.0]
        for yy, r in zip(y, values, strict=True):
            if r is None or not math.isfinite(r["estimate"]):
                continue
            colour = _colour(r)
            lo, hi = r["lo"], r["hi"]
            if math.isfinite(lo) and math.isfinite(hi):
                ax.plot([lo, hi], [yy, yy], color=colour, lw=1.2)
                bounds += [lo, hi]
            ax.plot([r["estimate"]], [yy], "o", color=colour, ms=3.5)
            bounds.append(r["estimate"])
        ax.axvline(1.0, color="black", lw=0.8, ls="--")
        ax.set_xscale("log")
        _log_ticks(ax, min(bounds), max(bounds))
        ax.set_ylim(max(y) + 0.8, -0.8)
        ax.set_yticks(y)
        ax.set_yticklabels(labels if i == 0 else [""] * len(labels), fontsize=FONT)
        ax.tick_params(axis="x", labelsize=FONT)
        ax.set_title(titles.get(metric, metric), fontsize=FONT + 1)
        ax.set_xlabel(f"ratio to {baseline} (log scale)", fontsize=FONT)
        ax.grid(axis="x", lw=0.3, alpha=0.5)
    return fig


def _colour(r: pd.Series) -> str:
    if r["verdict"] == "no clear difference":
        return OTHER
    return BETTER if (r["verdict"] == "clearly lower") == bool(r["lower_is_better"]) else WORSE


def _positions(lines: list[int]) -> list[float]:
    """Row centres in 'row units': a wrapped label takes more room."""
    out, at = [], 0.0
    for n in lines:
        step = max(1.0, (n + 0.6) / 1.6)
        out.append(at + step / 2)
        at += step
    return out


def _log_ticks(ax: Any, lo: float, hi: float) -> None:
    """Limits padded around [lo, hi] and 1, and at least three plain-number ticks."""
    a, b = math.log(min(lo, 1.0)), math.log(max(hi, 1.0))
    pad = max(0.04, 0.08 * (b - a))
    xlo, xhi = math.exp(a - pad), math.exp(b + pad)
    ax.set_xlim(xlo, xhi)
    span = math.log(xhi) - math.log(xlo)
    ticks: list[float] = []
    for t in [1.0, *sorted(_nice(), key=lambda v: abs(math.log(v)))]:
        inside = xlo <= t <= xhi
        if inside and all(abs(math.log(t / u)) >= span / 6 for u in ticks):
            ticks.append(t)  # nearest 1 first, then outwards, at least a sixth apart
    ax.xaxis.set_major_locator(matplotlib.ticker.FixedLocator(sorted(ticks)))
    ax.xaxis.set_minor_locator(matplotlib.ticker.NullLocator())
    ax.xaxis.set_major_formatter(matplotlib.ticker.FuncFormatter(lambda v, _: f"{v:g}"))


def _nice() -> list[float]:
    mantissas = (1.0, 2.0, 5.0)
    wide = [m * 10.0**e for e in range(-4, 5) for m in mantissas]
    close = [0.5, 0.6, 0.7, 0.8, 0.9, 0.95, 0.98, 0.99, 1.01, 1.02, 1.05, 1.1, 1.25, 1.5]
    return sorted(set(wide) | set(close))
