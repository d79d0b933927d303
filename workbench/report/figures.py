"""Matplotlib figures (no pyplot, no global state) saved as byte-identical SVG on every rerun.

Inputs are the small downsampled traces of `workbench.study.results` and the numeric tables of
`workbench.report.tables`; nothing here simulates.
"""

from __future__ import annotations

import io
import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import matplotlib
import matplotlib.ticker
import numpy as np
import pandas as pd
from matplotlib.figure import Figure

from workbench.report.figure_fit import SVG_RC, fit_to_content, wrap
from workbench.report.figure_grid import (
    colours,
    figure_title,
    grid_figure,
    legend_below,
    panel_title,
)
from workbench.study.results import atomic_write_bytes

AXES = ("x", "y", "z")
REF_STYLE = {"color": "black", "lw": 1.0, "ls": "--", "label": "reference"}

Line = tuple[str, dict[str, Any] | None]  # (label, trace)


def save_svg(fig: Figure, path: Path) -> None:
    """SVG with a fixed hash salt and no date, written atomically: reruns give identical bytes."""
    buf = io.BytesIO()
    with matplotlib.rc_context(SVG_RC):
        fig.savefig(buf, format="svg", metadata={"Date": None})
    atomic_write_bytes(path, buf.getvalue())


def new_figure(width: float, height: float, **adjust: float) -> Figure:
    """A Figure with fixed margins (`subplots_adjust`): a layout engine doubles the draw time."""
    with matplotlib.rc_context(SVG_RC):
        fig = Figure(figsize=(width, height))
    fig.subplots_adjust(**adjust)
    return fig


def _suffix(trace: dict[str, Any]) -> str:
    status = trace.get("status", "ok")
    if status == "ok":
        return ""
    t = trace.get("fail_time")
    return f" ({status}" + (f" at t = {t:.3g} s)" if t is not None else ")")


def _plot3d(ax: Any, lines: Sequence[Line], styles: dict[str, dict[str, Any]] | None = None):
    ref_done = False
    for label, tr in lines:
        if tr is None:
            continue
        if not ref_done:
            r = tr["eta_r"]
            ax.plot(r[:, 0], r[:, 1], r[:, 2], **REF_STYLE)
            ref_done = True
        e = tr["eta"]
        style = (styles or {}).get(label, {})
        ax.plot(e[:, 0], e[:, 1], e[:, 2], lw=0.9, label=label + _suffix(tr), **style)
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_zlabel("z (m)")
    ax.invert_zaxis()  # z is depth, positive down


def _styles(panels: Sequence[tuple[str, Sequence[Line]]]) -> dict[str, dict[str, Any]]:
    return colours([label for _, lines in panels for label, _ in lines])


def _entries(styles: dict[str, dict[str, Any]], reference: bool) -> list:
    ref = [("reference", {"color": "black", "ls": "--"})] if reference else []
    return ref + list(styles.items())


def _status_notes(lines: Sequence[Line]) -> str:
    """The runs of a panel that did not finish ok ('MPC diverged at t = 3 s'), one per line."""
    notes = [f"{label}{_suffix(tr)}" for label, tr in lines if tr is not None and _suffix(tr)]
    return "\n".join(notes)


def fig_3d_panels(panels: Sequence[tuple[str, Sequence[Line]]], title: str) -> Figure:
    """One 3D subplot per panel (title, lines), reference drawn once per panel, at most three
    per row; one legend (the same colour per label in every panel) under them."""
    styles = _styles(panels)
    fig, axes = grid_figure(len(panels), 3.0, 3.0, gap_w=0.5, gap_h=1.0, projection="3d")
    for ax, (ptitle, lines) in zip(axes, panels, strict=True):
        _plot3d(ax, lines, styles)
        notes = _status_notes(lines)
        panel_title(ax, ptitle + (f"\n{notes}" if notes else ""), 3.0)
    figure_title(fig, title, axes)
    legend_below(fig, axes, _entries(styles, True), gap_in=0.35)
    return fit_to_content(fig)


def fig_tracking(trace: dict[str, Any] | None, title: str) -> Figure:
    """Figure 4 style: 3D tracking and position vs time per axis, reference dashed."""
    fig = new_figure(11, 3.2, left=0.02, right=0.98, bottom=0.15, top=0.85, wspace=0.35)
    ax3 = fig.add_subplot(1, 4, 1, projection="3d")
    _plot3d(ax3, [("EnKF-TDE", trace)])
    for i, axis in enumerate(AXES):
        ax = fig.add_subplot(1, 4, i + 2)
        if trace is not None:
            ax.plot(trace["t"], trace["eta_r"][:, i], **REF_STYLE)
            ax.plot(trace["t"], trace["eta"][:, i], lw=0.9, label="vehicle")
        ax.set_xlabel("t (s)")
        ax.set_ylabel(f"{axis} (m)")
        ax.legend(fontsize=6)
    fig.suptitle(wrap(title, 10.5, 10))
    return fit_to_content(fig)


def fig_errors(columns: Sequence[tuple[str, Sequence[Line]]], title: str) -> Figure:
    """Figure 7 style: tracking error eta_r - eta vs time, one panel of three stacked axes
    (x, y, z, each named) per column, at most three columns per row; one shared legend."""
    styles = _styles(columns)
    panel_w, axis_h, axis_gap = 3.0, 1.25, 0.12
    fig, blocks = grid_figure(len(columns), panel_w, 3 * axis_h + 2 * axis_gap, gap_w=0.95,
                              gap_h=1.0)  # fmt: skip
    axes_all = []
    for block, (ctitle, lines) in zip(blocks, columns, strict=True):
        pos = block.get_position()
        block.remove()  # a placeholder: its box holds the three axes
        w_in, h_in = fig.get_size_inches()
        for i, axis in enumerate(AXES):
            bottom = pos.y1 * h_in - (i + 1) * axis_h - i * axis_gap
            ax = fig.add_axes([pos.x0, bottom / h_in, pos.width, axis_h / h_in])
            axes_all.append(ax)
            _error_axis(ax, lines, i, styles)
            ax.set_ylabel(f"{axis} error (m)")
            ax.text(0.01, 0.96, axis, transform=ax.transAxes, ha="left", va="top",
                    fontsize=9, fontweight="bold")  # fmt: skip
            if i == 0:
                notes = _status_notes(lines)
                panel_title(ax, ctitle + (f"\n{notes}" if notes else ""), panel_w)
            if i < 2:
                ax.tick_params(labelbottom=False)
            else:
                ax.set_xlabel("t (s)")
    figure_title(fig, title, axes_all)
    legend_below(fig, axes_all, _entries(styles, False))
    return fit_to_content(fig)


def _error_axis(ax: Any, lines: Sequence[Line], i: int, styles: dict[str, dict[str, Any]]):
    peak = 0.0
    for label, tr in lines:
        if tr is None:
            continue
        err = tr["eta_r"][:, i] - tr["eta"][:, i]
        ax.plot(tr["t"], err, lw=0.8, label=label + _suffix(tr), **styles.get(label, {}))
        if np.isfinite(err).any():
            peak = max(peak, float(np.nanmax(np.abs(err))))
    ax.set_yscale("symlog", linthresh=0.1)  # small errors visible beside large ones
    ticks = [v for v in (0.1, 1.0, 10.0, 100.0, 1000.0) if v <= max(peak, 0.1) * 1.5]
    ax.set_yticks([-v for v in reversed(ticks)] + [0.0] + ticks)
    ax.set_yticklabels([f"{v:g}" for v in [-v for v in reversed(ticks)] + [0.0] + ticks])
    ax.yaxis.set_minor_locator(matplotlib.ticker.NullLocator())
    ax.grid(alpha=0.3)


def _label(row: pd.Series, label_cols: Sequence[str]) -> str:
    return ", ".join(f"{row[c]}" if c != "case" else f"case {row[c]}" for c in label_cols)


def fig_rms_bars(table: pd.DataFrame, label_cols: Sequence[str], title: str) -> Figure:
    """Mean RMS per cell with 95% CI bars (whole run and steady state), paper values as
    black diamonds; one panel per axis, log scale. Cells without a value are left empty."""
    fig = new_figure(11, 4.2, left=0.06, right=0.99, bottom=0.42, top=0.88, wspace=0.25)
    for i, axis in enumerate(AXES):
        ax = fig.add_subplot(1, 3, i + 1)
        sub = table[table["axis"] == axis].reset_index(drop=True)
        xs = np.arange(len(sub))
        for off, kind in ((-0.18, "whole"), (0.18, "steady")):
            mean = sub[f"{kind}_mean"].astype(float).to_numpy()
            lo = sub[f"{kind}_lo"].astype(float).to_numpy()
            hi = sub[f"{kind}_hi"].astype(float).to_numpy()
            err = np.vstack([np.nan_to_num(mean - lo), np.nan_to_num(hi - mean)])
            ax.bar(xs + off, np.nan_to_num(mean), 0.36, yerr=err, capsize=2, label=kind)
        paper = sub["paper"].astype(float).to_numpy()
        ax.plot(xs, paper, "kD", ms=4, label="paper")
        ax.set_yscale("log")
        ax.set_xticks(xs)
        ax.set_xticklabels([_label(r, label_cols) for _, r in sub.iterrows()], rotation=70)
        ax.set_title(f"{axis}")
        ax.set_ylabel("RMS error (m)")
        if i == 0:
            ax.legend(fontsize=6)
    fig.suptitle(wrap(title, 10.5, 10))
    return fit_to_content(fig)


PerSecond = tuple[str, float, float, float]  # label, mean, lo, hi (ms per simulated second)


def fig_step_time(
    lines: Sequence[tuple[str, list[float]]],
    title: str,
    per_second: Sequence[PerSecond] = (),
) -> Figure:
    """Distribution (percentiles 0-100 -> ECDF) of per-step compute time of one run each; the
    legend under the axes, the title wrapped to the figure's width. With `per_second`, a second
    panel compares like with like: compute per simulated second, holds included (an MPC that
    decides every Ts is cheap per second and dear per decision), mean and 95 % interval over
    the timed seeds."""
    styles = colours([label for label, pct in lines if len(pct)])
    rates = [r for r in per_second if finite(r[1])]
    fig, axes = grid_figure(2 if rates else 1, 6.0 if not rates else 4.2, 3.2, gap_w=1.6)
    ax = axes[0]
    for label, pct in lines:
        if not len(pct):
            continue
        ax.plot(pct, np.linspace(0, 1, len(pct)), lw=1.0, label=label, **styles[label])
    ax.set_xscale("log")
    ax.set_xlabel("compute time per decision step (us)")
    ax.set_ylabel("fraction of steps")
    ax.grid(True, which="both", alpha=0.3)
    if rates:
        panel_title(ax, "per decision step", 4.2)
        _per_second_panel(axes[1], rates, styles)
    figure_title(fig, title, axes)
    legend_below(fig, axes, list(styles.items()))
    return fit_to_content(fig)


def _per_second_panel(ax: Any, rates: Sequence[PerSecond], styles: dict[str, Any]) -> None:
    ys = np.arange(len(rates))[::-1]
    for y, (label, mean, lo, hi) in zip(ys, rates, strict=True):
        colour = styles.get(label, {}).get("color", "k")
        if finite(lo) and finite(hi):
            ax.plot([lo, hi], [y, y], color=colour, lw=1.4)
        ax.plot([mean], [y], "o", color=colour, ms=4)
    ax.set_yticks(ys)
    ax.set_yticklabels([wrap(r[0], 1.6, 8) for r in rates], fontsize=8)
    ax.set_xscale("log")
    ax.set_xlabel("compute per simulated second (ms), holds included")
    ax.grid(True, which="both", axis="x", alpha=0.3)
    panel_title(ax, "per simulated second: mean, 95% CI over the timed seeds", 4.2)


def fig_run_time(table: pd.DataFrame, label_cols: Sequence[str], title: str) -> Figure:
    """Whole-run controller compute time per cell (timing pass: median, min-max over the timed
    runs) vs the paper's."""
    fig = new_figure(7, 4.2, left=0.1, right=0.98, bottom=0.3, top=0.9)
    ax = fig.add_subplot(1, 1, 1)
    xs = np.arange(len(table))
    mid = table["compute_s"].astype(float).to_numpy()
    lo = table["compute_min_s"].astype(float).to_numpy()
    hi = table["compute_max_s"].astype(float).to_numpy()
    err = np.vstack([np.nan_to_num(mid - lo), np.nan_to_num(hi - mid)])
    ax.bar(xs, np.nan_to_num(mid), 0.6, yerr=err, capsize=2, label="ours (serial timing pass)")
    ax.plot(xs, table["paper"].astype(float), "kD", ms=4, label="paper (MATLAB)")
    ax.set_yscale("log")
    ax.set_xticks(xs)
    ax.set_xticklabels([_label(r, label_cols) for _, r in table.iterrows()], rotation=70)
    ax.set_ylabel("s per run")
    ax.legend(fontsize=6)
    ax.set_title(wrap(title, 6.5, 10))
    return fit_to_content(fig)


def finite(x: Any) -> bool:
    return isinstance(x, (int, float)) and math.isfinite(x)
