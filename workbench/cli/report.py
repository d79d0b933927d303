"""`python -m workbench report`: re-render a report from its data/ without simulating.

Missing or damaged data (no results database, a file that is not one, a manifest without
experiments, fewer runs than the manifest counts, a value outside its column's rule) is one line
naming the file and what is wrong, never a traceback and never a report silently built from
part of the runs; `--debug` shows the traceback. An output directory of the old layout (a JSON
file per run) is converted into the database first, saying so on stderr.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from workbench.errors import UserError
from workbench.study.outdir import read_owner
from workbench.study.results import ResultStore, StoreError


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--out", default="reports", help="report directory (default reports/)")


def check_data(out: str) -> None:
    """The results database holds a manifest, every run it counts, and values that mean what
    their columns say (the schema's rules)."""
    try:
        _check_data(out)
    except UserError as exc:
        raise UserError(for_owner(str(exc), out)) from None


def for_owner(text: str, out: str) -> str:
    """Advice to rerun `compare` rewritten for the directory's owner: a study's report is
    rebuilt by its study (a compare into it would be refused, or with --force replace it)."""
    owner = read_owner(Path(out))
    if owner is None or owner.kind != "study":
        return text
    if owner.identity.startswith("python:"):
        command, resume = "run_study(...)", "run_study(..., resume=True)"
    else:
        command = f"study {owner.identity} --out {out}"
        resume = f"{command} --resume"
    return text.replace("`compare --resume`", f"`{resume}`").replace("`compare`", f"`{command}`")


def _check_data(out: str) -> None:
    store = ResultStore(out, readonly=True)
    if not store.exists():
        raise UserError(
            f"--out={out!r}: no {Path(out) / 'data' / 'results.sqlite'}; run `compare` or "
            "`study` first"
        )
    with store:
        notice = store.upgrade()
        if notice:
            print(f"report: {notice}", file=sys.stderr)
        store.validate()


def _short(exc: BaseException) -> str:
    text = f"{type(exc).__name__}: {exc}".splitlines()[0]
    return text if len(text) <= 160 else text[:157] + "..."


def execute(args: argparse.Namespace) -> int:
    from workbench.report.html import render_report  # heavy (pandas, matplotlib): used here only

    check_data(args.out)
    try:
        path = render_report(args.out)
    except OSError as exc:  # writing the report failed (a full disk, a read-only file): no damage
        where = f": {exc.filename}" if exc.filename else ""
        raise UserError(
            f"--out={args.out!r}: cannot write the report ({exc.strerror or _short(exc)}{where}); "
            "the data is untouched: free space or fix the permissions, then rerun `report`"
        ) from exc
    except (ValueError, KeyError, TypeError, AttributeError, IndexError) as exc:
        text = (
            f"--out={args.out!r}: the report data is damaged or from another version "
            f"({_short(exc)}); rerun `compare` (--resume reuses the finished runs)"
        )
        raise UserError(for_owner(text, args.out)) from exc
    except StoreError as exc:  # e.g. a damaged trace: rebuilt by the directory's own command
        raise StoreError(for_owner(str(exc), args.out)) from None
    print(f"report: {path}")
    return 0
