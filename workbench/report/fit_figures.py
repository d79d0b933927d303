"""The figure of a fit: ours / paper per value of one table for its confirmed combinations (the
tables' readings, the closest, the closest realizable) on the held-out seeds, on a log axis with
a dashed line at 1 and the "reproduces" band shaded; one row per value of the table, sized to
its rows and labels (`figure_fit.fit_to_content`)."""

from __future__ import annotations

import math
from typing import Any

import matplotlib.ticker
import pandas as pd
from matplotlib.figure import Figure

from workbench.report.figure_fit import fit_to_content, wrap
from workbench.report.figures import new_figure
from workbench.study.fit_score import BAND

ROW_IN = 0.16  # height of one value's row (inches)
PANEL_IN = 4.0
MARKERS = ("o", "s", "D")


def _label(r: pd.Series) -> str:
    n = r.get("ensemble_N")
    ensemble = f", N={int(n)}" if n is not None and pd.notna(n) else ""
    return f"{r['controller']}, case {r['noise_case']}{ensemble}, {r['axis']}"


def fig_fit_ratios(confirmed: list[dict[str, Any]], title: str) -> Figure:
    """`confirmed`: `workbench.report.fit_outcome.confirmed` of one table (each with its
    `what` and its per-value `ratios`)."""
    keys = ["controller", "noise_case", "ensemble_N", "axis"]
    first = confirmed[0]["ratios"].drop_duplicates(keys)
    labels = [_label(r) for _, r in first.iterrows()]
    height = max(1.5, ROW_IN * len(labels)) + 1.2
    fig = new_figure(PANEL_IN + 2.0, height, left=0.3, right=0.95, top=0.85, bottom=0.2)
    ax = fig.add_subplot(1, 1, 1)
    ax.axvspan(*BAND, color="tab:green", alpha=0.12, lw=0)
    ax.axvline(1.0, color="black", lw=0.8, ls="--")
    values = [1.0, *BAND]
    for k, c in enumerate(confirmed):
        r = c["ratios"].drop_duplicates(keys).set_index(keys)["ratio"]
        x = [r.get(tuple(row[keys])) for _, row in first.iterrows()]
        y = [i for i, v in enumerate(x) if v is not None and math.isfinite(v) and v > 0]
        xs = [x[i] for i in y]
        values += xs
        ax.plot(xs, y, MARKERS[k % len(MARKERS)], ms=3.5, label=wrap(c["what"], 2.0, 7),
                alpha=0.85)  # fmt: skip
    ax.set_xscale("log")
    lo, hi = min(values), max(values)
    ax.set_xlim(lo / 1.15, hi * 1.15)
    ax.xaxis.set_major_formatter(matplotlib.ticker.FuncFormatter(lambda v, _: f"{v:g}"))
    ax.xaxis.set_minor_formatter(matplotlib.ticker.NullFormatter())
    ax.set_ylim(len(labels) - 0.5, -0.5)
    ax.set_yticks(range(len(labels)))
    ax.set_yticklabels(labels, fontsize=6)
    ax.set_xlabel(f"ours / paper (log scale; shaded: {BAND[0]:g}-{BAND[1]:g})")
    ax.set_title(wrap(title, PANEL_IN + 1.0, 9), fontsize=9)
    ax.legend(fontsize=6, loc="upper center", bbox_to_anchor=(0.5, -0.12 - 0.6 / height),
              ncol=len(confirmed), frameon=False)  # fmt: skip
    return fit_to_content(fig)
