"""`python -m workbench report`: re-render a report from its data/ without simulating.

Damaged data (a truncated or hand-edited runs.csv or manifest.json) is one line naming the
file and what is wrong, never a traceback and never a report silently built from part of the
runs; `--debug` shows the traceback.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from workbench.errors import UserError


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--out", default="reports", help="report directory (default reports/)")


def check_data(out: str) -> None:
    """The manifest is a JSON table and runs.csv holds every run the manifest counts."""
    data = Path(out) / "data"
    if not (data / "manifest.json").is_file() or not (data / "runs.csv").is_file():
        raise UserError(
            f"--out={out!r}: no {data}/manifest.json and runs.csv; run `compare` or `study` first"
        )
    try:
        manifest = json.loads((data / "manifest.json").read_text(encoding="utf-8"))
    except (OSError, ValueError) as exc:
        raise UserError(
            f"{data / 'manifest.json'}: damaged ({_short(exc)}); rerun `compare`"
        ) from None
    if not isinstance(manifest, dict) or not isinstance(manifest.get("experiments"), list):
        raise UserError(
            f"{data / 'manifest.json'}: damaged (no list of experiments); rerun `compare`"
        )
    import pandas as pd  # heavy: imported by the command that needs it

    try:
        runs = pd.read_csv(data / "runs.csv")
    except (OSError, ValueError) as exc:
        raise UserError(f"{data / 'runs.csv'}: damaged ({_short(exc)}); rerun `compare`") from None
    expected = (manifest.get("settings") or {}).get("runs")
    if isinstance(expected, int) and len(runs) != expected:
        raise UserError(
            f"{data / 'runs.csv'}: damaged ({len(runs)} rows, the manifest counts {expected} "
            "runs); rerun `compare --resume` to rebuild it from the saved runs"
        )


def _short(exc: BaseException) -> str:
    text = f"{type(exc).__name__}: {exc}".splitlines()[0]
    return text if len(text) <= 160 else text[:157] + "..."


def execute(args: argparse.Namespace) -> int:
    from workbench.report.html import render_report  # heavy (pandas, matplotlib): used here only

    check_data(args.out)
    try:
        path = render_report(args.out)
    except (OSError, ValueError, KeyError, TypeError, AttributeError, IndexError) as exc:
        raise UserError(
            f"--out={args.out!r}: the report data is damaged or from another version "
            f"({_short(exc)}); rerun `compare` (--resume reuses the finished runs)"
        ) from exc
    print(f"report: {path}")
    return 0
