"""Figures of a search: the objective's history (each trial's value and the best so far)."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from matplotlib.figure import Figure

from workbench.report.figure_fit import fit_to_content, wrap
from workbench.report.figures import new_figure


def fig_history(studies: Sequence[dict[str, Any]], title: str, ylabel: str) -> Figure:
    """One panel per searched study: trial values (dots) and the best so far (a step line);
    the title wrapped to the panels' width and the canvas sized to what is drawn."""
    n = max(1, len(studies))
    width = 3.8 * n
    fig = new_figure(width, 3.0, left=0.1, right=0.98, bottom=0.18, top=0.8, wspace=0.35)
    for j, s in enumerate(studies):
        ax = fig.add_subplot(1, n, j + 1)
        done = [h for h in s["history"] if h["value"] is not None]
        ax.plot([h["trial"] for h in done], [h["value"] for h in done], ".", ms=4,
                color="0.55", label="trial")  # fmt: skip
        best = [h for h in s["history"] if h["best_so_far"] is not None]
        ax.step([h["trial"] for h in best], [h["best_so_far"] for h in best], where="post",
                lw=1.3, label="best so far")  # fmt: skip
        ax.set_title(s["name"], fontsize=9)
        ax.set_xlabel("trial")
        if j == 0:
            ax.set_ylabel(ylabel)
            ax.legend(fontsize=6)
    fig.suptitle(wrap(title, width, 10))
    return fit_to_content(fig)  # long tick labels or titles grow the canvas, never get cut
