"""`python -m workbench plot TRACE.npz -o FILE.svg|png`: look at one run.

TRACE is what `run --out FILE.npz` saved (lossless; a .csv trace is a table for other tools).
Matplotlib is imported only when the command runs."""

from __future__ import annotations

import argparse
import zipfile
from pathlib import Path

from workbench.cli.checks import out_file
from workbench.errors import UserError


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("trace", help="a trace saved by `run --out FILE.npz`")
    parser.add_argument("-o", "--out", required=True, help="output figure, .svg or .png")


def execute(args: argparse.Namespace) -> int:
    from workbench.report.trace_plot import FORMATS, save_trace_figure
    from workbench.sim.trace import Trace

    src, out = Path(args.trace), Path(args.out)
    if out.suffix.lower().lstrip(".") not in FORMATS:
        raise UserError(f"-o={args.out!r}: allowed suffixes .svg, .png")
    out_file("-o", args.out)  # before the trace is read and drawn
    if src.suffix.lower() != ".npz":
        raise UserError(f"trace={args.trace!r}: expected a .npz trace (`run --out FILE.npz`)")
    if not src.is_file():
        raise UserError(f"trace={args.trace!r}: file not found")
    try:
        trace = Trace.load(src)
    except (OSError, KeyError, ValueError, TypeError, zipfile.BadZipFile) as exc:
        raise UserError(f"trace={args.trace!r}: not a trace saved by `run --out` ({exc})") from None
    try:
        save_trace_figure(trace, out)
    except ValueError as exc:
        raise UserError(str(exc)) from None
    print(f"plot: {trace.controller} on {trace.scenario}, seed {trace.seed} -> {out}")
    return 0
