"""Panel grids laid out in inches from their content, one shared legend below them, and one
colour per label across panels: the pieces every report figure of many panels is built from.

Panels keep a readable size whatever their number (at most `MAX_COLS` per row, more rows
instead of narrower panels); `figure_fit.fit_to_content` then sizes the canvas to what is drawn.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import matplotlib
from matplotlib.figure import Figure
from matplotlib.lines import Line2D

from workbench.report.figure_fit import CHAR_W, SVG_RC, wrap

MAX_COLS = 3
LEGEND_FONT = 7.0
TITLE_FONT = 8.0
LINE_IN = 1.35 / 72  # one line of text per point of font size, inches
LINESTYLES = ("-", "--", ":", "-.")


def text_height(text: str, fontsize: float) -> float:
    """Inches taken by `text` (its lines) at `fontsize` points."""
    return (text.count("\n") + 1) * fontsize * LINE_IN


def colours(labels: Sequence[str]) -> dict[str, dict[str, Any]]:
    """One line style per label, the same in every panel (tab10, then dashed, dotted, ...)."""
    out: dict[str, dict[str, Any]] = {}
    for i, label in enumerate(dict.fromkeys(labels)):
        out[label] = {"color": f"C{i % 10}", "ls": LINESTYLES[(i // 10) % len(LINESTYLES)]}
    return out


def grid_figure(
    n: int,
    panel_w: float,
    panel_h: float,
    *,
    gap_w: float = 0.9,
    gap_h: float = 0.9,
    top: float = 0.6,
    ncols: int | None = None,
    projection: str | None = None,
) -> tuple[Figure, list[Any]]:
    """A figure of `n` panels of `panel_w` x `panel_h` inches, row by row, `gap_w` / `gap_h`
    inches between them (room for tick labels, axis labels and panel titles) and `top` inches
    above them for the figure title."""
    cols = max(1, min(n, ncols or MAX_COLS))
    rows = max(1, math.ceil(n / cols))
    width = cols * panel_w + (cols - 1) * gap_w + 1.0
    height = rows * panel_h + (rows - 1) * gap_h + top + 0.6
    with matplotlib.rc_context(SVG_RC):
        fig = Figure(figsize=(width, height))
    axes = []
    for k in range(n):
        r, c = divmod(k, cols)
        left = 0.8 + c * (panel_w + gap_w)
        bottom = height - top - (r + 1) * panel_h - r * gap_h
        rect = [left / width, bottom / height, panel_w / width, panel_h / height]
        axes.append(fig.add_axes(rect, projection=projection))
    return fig, axes


def figure_title(fig: Figure, title: str, axes: Sequence[Any], gap_in: float = 0.15) -> None:
    """The figure's title, wrapped to the figure's width, above the highest panel title."""
    w_in, h_in = fig.get_size_inches()
    text = wrap(title, max(w_in - 0.4, 2.0), TITLE_FONT + 1)
    top = max((ax.get_position().y1 for ax in axes), default=1.0) * h_in
    over = max((text_height(ax.get_title(), TITLE_FONT) for ax in axes), default=0.0)
    y = top + over + gap_in + 0.1
    fig.text(0.5, y / h_in, text, ha="center", va="bottom", fontsize=TITLE_FONT + 1)


def panel_title(ax: Any, title: str, width_in: float) -> None:
    ax.set_title(wrap(title, width_in, TITLE_FONT), fontsize=TITLE_FONT)


def legend_below(
    fig: Figure, axes: Sequence[Any], entries: Sequence[tuple[str, dict[str, Any]]], gap_in=0.55
) -> None:
    """One legend for every panel, centred under the lowest row, in as many columns as its
    longest label allows on the figure's width (labels wrapped to 40 characters)."""
    if not entries or not axes:
        return
    w_in, h_in = fig.get_size_inches()
    labels = [wrap(label, 40 * LEGEND_FONT * CHAR_W / 72, LEGEND_FONT) for label, _ in entries]
    longest = max(len(line) for label in labels for line in label.split("\n"))
    col_in = longest * LEGEND_FONT * CHAR_W / 72 + 0.45
    ncol = max(1, min(len(labels), int(max(w_in - 0.4, col_in) / col_in)))
    handles = [Line2D([], [], lw=1.4, **style) for _, style in entries]
    bottom = min(ax.get_position().y0 for ax in axes) * h_in
    holder = fig.add_axes([0.1, (bottom - gap_in) / h_in, 0.8, 0.001])
    holder.axis("off")
    holder.legend(handles, labels, loc="upper center", bbox_to_anchor=(0.5, 0.0), ncol=ncol,
                  fontsize=LEGEND_FONT, frameon=False, handlelength=2.2)  # fmt: skip


def ticks_fit(labels: Sequence[str], spacing_in: float, fontsize: float = 8.0) -> bool:
    """Whether horizontal tick labels `spacing_in` apart stay clear of each other."""
    longest = max((len(s) for s in labels), default=0)
    return longest * fontsize * CHAR_W / 72 <= 0.85 * spacing_in
