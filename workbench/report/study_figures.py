"""Figures of a researcher's study: a metric vs each swept value (mean, 95% CI), laid out from
their content (`figure_grid`) and sized to it (`figure_fit`), saved as byte-identical SVG."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pandas as pd
from matplotlib.figure import Figure

from workbench.report import sweep_text
from workbench.report.figure_fit import fit_to_content
from workbench.report.figure_grid import colours, figure_title, grid_figure, legend_below, ticks_fit
from workbench.report.study_tables import unit

MAX_TICKS = 25  # labelled sweep values per axis; a longer sweep labels every k-th
PANEL_W, PANEL_H = 3.0, 2.4  # inches
LOG_SPAN = 30.0  # intervals spanning more than this factor are drawn on a log axis


def _text(v: Any) -> str:
    """A swept value as the table's label column holds it (the key that finds its position)."""
    if isinstance(v, list):
        return ", ".join(map(str, v))
    return f"{v:g}" if isinstance(v, float) else str(v)


def fig_sweep(
    table: pd.DataFrame, field: str, values: list[Any], columns: list[str], title: str
) -> Figure:
    """One panel per metric column; x = the swept values (in file order, evenly spaced,
    written as what they mean: the component that varies and its unit), one line per
    combination of the other labels that vary (scenario, other sweeps, controller), with one
    legend under the panels. A sweep of more than MAX_TICKS values labels every k-th value
    and shows the interval as a band."""
    n = len(columns)
    others = [c for c in _label_cols(table) if c != field]
    shown = [c for c in others if table[c].astype(str).nunique() > 1] or others[-1:]
    xs = np.arange(len(values))
    keys = [_text(v) for v in values]
    where = {k: i for i, k in enumerate(keys)}
    groups = [
        (_name(name, others, shown), [where.get(_text(v), -1) for v in group[field]], group)
        for name, group in table.groupby(others, sort=False)
    ]
    styles = colours([name for name, _, _ in groups])
    ticks = xs[:: max(1, math.ceil(len(xs) / MAX_TICKS))]  # a long sweep: every k-th label
    tick_labels = [sweep_text.tick_text(field, values, values[t]) for t in ticks]
    flat = ticks_fit(tick_labels, PANEL_W / max(1, len(ticks)))
    fig, axes = grid_figure(n, PANEL_W, PANEL_H, gap_w=0.9, gap_h=1.1 if flat else 1.6)
    for ax, col in zip(axes, columns, strict=True):
        for j, (name, pos, group) in enumerate(groups):
            mean, lo, hi = (
                _along(pos, group[f"{col}_{s}"].to_numpy(float), len(keys))
                for s in ("mean", "lo", "hi")
            )
            err = np.vstack([np.nan_to_num(mean - lo), np.nan_to_num(hi - mean)])
            x = xs + 0.03 * j
            style = styles[name]
            if len(keys) <= MAX_TICKS:
                ax.errorbar(x, mean, yerr=err, capsize=2, lw=0.9, marker="o", ms=3, label=name,
                            color=style["color"], ls=style["ls"])  # fmt: skip
            else:  # a dense sweep: the interval as a band (thousands of error bars draw slowly)
                ax.plot(x, mean, lw=0.9, label=name, **style)
                ax.fill_between(x, mean - err[0], mean + err[1], color=style["color"], alpha=0.25,
                                lw=0)  # fmt: skip
        _scale(ax, table, col)
        ax.set_xticks(ticks)
        if flat:
            ax.set_xticklabels(tick_labels)
        else:
            ax.set_xticklabels(tick_labels, rotation=30, ha="right", rotation_mode="anchor")
        ax.set_xlabel(sweep_text.axis_label(field, values))
        u = unit(col)
        ax.set_ylabel(f"{col}" + (f" ({u})" if u else ""))
        ax.grid(alpha=0.3)
    figure_title(fig, title, axes)
    legend_below(fig, axes, list(styles.items()), gap_in=0.75 if flat else 1.1)
    return fit_to_content(fig)


def _scale(ax: Any, table: pd.DataFrame, col: str) -> None:
    """A log y axis when every interval is positive and they span more than LOG_SPAN: the
    log-scale intervals of a positive metric from few seeds, readable beside small means."""
    lo, hi = (table[f"{col}_{s}"].to_numpy(float) for s in ("lo", "hi"))
    lo, hi = lo[np.isfinite(lo)], hi[np.isfinite(hi)]
    if len(lo) and len(hi) and lo.min() > 0 and hi.max() / lo.min() > LOG_SPAN:
        ax.set_yscale("log")


def _name(name: Any, others: list[str], shown: list[str]) -> str:
    """A line's legend label: the values of the labels that vary between lines."""
    parts = name if isinstance(name, tuple) else (name,)
    return ", ".join(str(p) for c, p in zip(others, parts, strict=True) if c in shown)


def _along(pos: list[int], values: np.ndarray, n: int) -> np.ndarray:
    """A group's values at their sweep positions (NaN where the group has no cell)."""
    out = np.full(n, np.nan)
    for p, v in zip(pos, values.tolist(), strict=True):
        if p >= 0:
            out[p] = v
    return out


def _label_cols(table: pd.DataFrame) -> list[str]:
    stop = list(table.columns).index("scenario_digest")
    return list(table.columns[:stop])
