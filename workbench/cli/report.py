"""`python -m workbench report`: re-render a report from its data/ without simulating."""

from __future__ import annotations

import argparse
from pathlib import Path

from workbench.errors import UserError


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--out", default="reports", help="report directory (default reports/)")


def execute(args: argparse.Namespace) -> int:
    from workbench.report.html import render_report  # heavy (pandas, matplotlib): used here only

    data = Path(args.out) / "data"
    if not (data / "manifest.json").is_file() or not (data / "runs.csv").is_file():
        raise UserError(
            f"--out={args.out!r}: no {data}/manifest.json and runs.csv; "
            "run `compare` or `study` first"
        )
    path = render_report(args.out)
    print(f"report: {path}")
    return 0
