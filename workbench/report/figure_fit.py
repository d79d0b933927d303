"""Figures sized to their content: measure what a figure draws and grow or trim its canvas so
every title, label, tick label and legend lies inside it, and say which text would not.

Without a layout engine (which doubles the draw time and cannot place 3-D axes): one draw on
an Agg canvas records every text actually drawn (`draw_text` calls, so ticks outside the view
are not counted), the union of their boxes with the axes' boxes gives the content, and
the axes and figure-level texts move so the content starts one pad in from each edge. Axes keep
their size in inches and text keeps its size in points, so one pass is exact.
"""

from __future__ import annotations

import textwrap
from typing import Any

import matplotlib
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.text import Text
from matplotlib.transforms import Bbox

SVG_RC = {"svg.hashsalt": "auv-workbench", "svg.fonttype": "none", "font.size": 8}
PAD_IN = 0.08  # blank margin around the content, inches
SLACK_PX = 0.5  # a text box may touch the edge by this much (rounding of the renderer)
CHAR_W = 0.58  # mean glyph width of the sans-serif font as a fraction of its size


def chars_per_line(width_in: float, fontsize: float) -> int:
    """How many characters of text at `fontsize` (points) fit on `width_in` inches."""
    return max(8, int(width_in * 72.0 / (fontsize * CHAR_W)))


def wrap(text: str, width_in: float, fontsize: float) -> str:
    """`text` broken into lines that fit `width_in` inches at `fontsize` points (existing line
    breaks kept); a word longer than a line is broken too."""
    width = chars_per_line(width_in, fontsize)
    return "\n".join(
        "\n".join(textwrap.wrap(line, width) or [""]) for line in str(text).split("\n")
    )


def drawn_texts(fig: Figure) -> list[tuple[Text, Bbox]]:
    """Every text the figure draws, with its box in display pixels (origin bottom left): the
    Text being drawn when the renderer is asked to draw glyphs (a multi-line text's lines do
    not name their Text, so `Text.draw` says which is drawing, for this one draw)."""
    canvas = FigureCanvasAgg(fig)
    renderer = canvas.get_renderer()
    seen: list[Text] = []
    current: list[Text] = []
    draw_glyphs, draw_text = renderer.draw_text, Text.draw

    def record(gc: Any, x: float, y: float, s: str, *a: Any, **k: Any) -> Any:
        if current and s.strip() and current[-1] not in seen:
            seen.append(current[-1])
        return draw_glyphs(gc, x, y, s, *a, **k)

    def drawing(self: Text, r: Any) -> Any:
        current.append(self)
        try:
            return draw_text(self, r)
        finally:
            current.pop()

    renderer.draw_text = record  # type: ignore[method-assign]
    Text.draw = drawing  # type: ignore[method-assign]
    try:
        with matplotlib.rc_context(SVG_RC):  # the sizes the saved SVG will have
            fig.draw(renderer)
    finally:
        Text.draw = draw_text  # type: ignore[method-assign]
        renderer.draw_text = draw_glyphs  # type: ignore[method-assign]
    return [(t, t.get_window_extent(renderer)) for t in seen]


def clipped_texts(fig: Figure) -> list[str]:
    """The texts that do not lie wholly inside the figure's canvas, each as 'text: box vs
    canvas' (empty when nothing is clipped). What a browser would cut off."""
    w, h = fig.bbox.width, fig.bbox.height
    out = []
    for text, box in drawn_texts(fig):
        inside = (
            box.x0 >= -SLACK_PX
            and box.y0 >= -SLACK_PX
            and box.x1 <= w + SLACK_PX
            and box.y1 <= h + SLACK_PX
        )
        if not inside:
            shown = text.get_text().replace("\n", " ")[:60]
            out.append(
                f"{shown!r}: [{box.x0:.0f}, {box.x1:.0f}] x [{box.y0:.0f}, {box.y1:.0f}] px"
                f" outside {w:.0f} x {h:.0f} px"
            )
    return out


def fit_to_content(fig: Figure, pad_in: float = PAD_IN) -> Figure:
    """Resize `fig` to its content plus `pad_in` on each side (growing it where a text sticks
    out, trimming blank margins), moving axes and figure-level texts with the content."""
    texts = drawn_texts(fig)
    dpi = fig.dpi
    # every text drawn and every axes' box (its lines, bars and markers lie inside it)
    boxes = [box for _, box in texts] + [ax.bbox for ax in fig.axes if ax.axison]
    if not boxes:
        return fig
    content = Bbox.union(boxes)
    w_in, h_in = fig.get_size_inches()
    x0, y0 = content.x0 / dpi, content.y0 / dpi
    new_w = content.width / dpi + 2 * pad_in
    new_h = content.height / dpi + 2 * pad_in
    dx, dy = pad_in - x0, pad_in - y0

    def moved(fx: float, fy: float) -> tuple[float, float]:
        return (fx * w_in + dx) / new_w, (fy * h_in + dy) / new_h

    for ax in fig.axes:
        pos = ax.get_position()
        left, bottom = moved(pos.x0, pos.y0)
        ax.set_position([left, bottom, pos.width * w_in / new_w, pos.height * h_in / new_h])
    for text in _figure_texts(fig):
        text.set_position(moved(*text.get_position()))
    fig.set_size_inches(new_w, new_h)
    return fig


def _figure_texts(fig: Figure) -> list[Text]:
    """Texts placed in figure fractions (suptitle, fig.text), which move with the content."""
    out = list(fig.texts)
    for name in ("_suptitle", "_supxlabel", "_supylabel"):
        t = getattr(fig, name, None)
        if t is not None and t not in out:
            out.append(t)
    return out
