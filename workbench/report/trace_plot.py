"""The figure of one saved run (`python -m workbench plot`): 3D path, per-axis tracking,
position error and command against time. Reads a Trace only; nothing here simulates."""

from __future__ import annotations

import io
from pathlib import Path
from typing import Any

import matplotlib
import numpy as np

from workbench.report.figure_fit import fit_to_content, wrap
from workbench.report.figures import SVG_RC, new_figure
from workbench.sim.trace import Trace
from workbench.study.results import atomic_write_bytes

AXES = ("x", "y", "z")
FORMATS = ("svg", "png")


def trace_figure(trace: Trace) -> Any:
    """A 2 x 2 grid: 3D path | tracking per axis / error per axis | command per axis."""
    fig = new_figure(11.0, 8.0, left=0.07, right=0.97, bottom=0.07, top=0.92, hspace=0.35)
    title = f"{trace.scenario} - {trace.controller} - seed {trace.seed}: {trace.status}"
    if trace.status != "ok" and trace.fail_time is not None:
        title += f" at t = {trace.fail_time:g} s"
    fig.suptitle(wrap(title, 10.5, 10))
    outer = fig.add_gridspec(2, 2, wspace=0.25)
    t, tk = trace.t, trace.t[: len(trace.tau)]

    ax3 = fig.add_subplot(outer[0, 0], projection="3d")
    ax3.plot(*trace.eta_r.T, "k--", lw=1.0, label="reference")
    ax3.plot(*trace.eta.T, lw=1.2, label="vehicle")
    ax3.set(xlabel="x (m)", ylabel="y (m)", zlabel="z (m)", title="path (earth frame)")
    ax3.invert_zaxis()  # z points down (depth)
    ax3.legend(loc="upper left", fontsize=7)

    panels = (
        (outer[0, 1], "tracking: reference (dashed) and vehicle", "position (m)"),
        (outer[1, 0], "position error e = reference - vehicle", "error (m)"),
        (outer[1, 1], "command tau (held over each period)", "force (N)"),
    )
    series = (
        lambda i: [(t, trace.eta_r[:, i], "k--"), (t, trace.eta[:, i], "-")],
        lambda i: [(t, trace.eta_r[:, i] - trace.eta[:, i], "-")],
        lambda i: [(tk, trace.tau[:, i], "-")],
    )
    for (spec, title_, unit), lines in zip(panels, series, strict=True):
        inner = spec.subgridspec(3, 1, hspace=0.15)
        for i, axis in enumerate(AXES):
            ax = fig.add_subplot(inner[i])
            for x, y, style in lines(i):
                if style == "-":
                    ax.plot(x, y, lw=0.9)
                else:
                    ax.plot(x, y, style, lw=0.9)
            ax.set_ylabel(f"{axis}", rotation=0, labelpad=8)
            ax.grid(alpha=0.3)
            if i == 0:
                ax.set_title(f"{title_} - {unit}", fontsize=8)
            if i < 2:
                ax.tick_params(labelbottom=False)
            else:
                ax.set_xlabel("t (s)")
    return fit_to_content(fig)  # long labels or titles grow the canvas, never get cut


def save_trace_figure(trace: Trace, path: str | Path) -> Path:
    """Write the figure as SVG or PNG (by suffix), atomically; SVG bytes repeat on rerun."""
    path = Path(path)
    fmt = path.suffix.lower().lstrip(".")
    if fmt not in FORMATS:
        raise ValueError(f"-o {str(path)!r}: allowed suffixes .svg, .png")
    if len(trace.t) == 0 or not np.isfinite(trace.eta).any():
        raise ValueError(f"trace of {trace.controller}: no samples to plot")
    fig = trace_figure(trace)
    buf = io.BytesIO()
    with matplotlib.rc_context(SVG_RC):
        fig.savefig(buf, format=fmt, dpi=110, metadata={"Date": None} if fmt == "svg" else None)
    atomic_write_bytes(path, buf.getvalue())
    return path
