"""`python -m workbench study FILE.toml`: a researcher's own Monte-Carlo comparison.

The study file (format: docs/studies.md, parser: workbench.study.studyfile) is only read
(tomllib); the controller files it names (`path.py:Class`) are imported, which executes them:
only load files you trust. Results go to OUT (default `<dir>/<stem>.report/` beside the study
file): index.html, tables/, figures/ and data/. The run goes through the same engine entry
point and the same flags as `compare` (workbench.cli.run_flags).
"""

from __future__ import annotations

import argparse
import sys
import time

from workbench.cli.report import for_owner
from workbench.cli.run_flags import (
    add_run_arguments,
    interrupted_message,
    notify,
    print_per_seed,
    progress_bar,
    settings_from_args,
)
from workbench.study.api import default_out, execute_study, load_study
from workbench.study.engine import RunsInterrupted, all_failed
from workbench.study.results import StoreError
from workbench.study.studyfile import MAX_SEEDS, read_study_toml


def configure(parser: argparse.ArgumentParser) -> None:
    parser.description = (
        "Run a study file (TOML: scenarios, controllers, sweeps, seeds, baseline; or a [search] "
        "table: tune or stress by search, docs/search.md) and write its report. Controller "
        "files it names are imported (executed): only load files you trust."
    )
    parser.add_argument("file", help="study file (TOML), see docs/studies.md")
    add_run_arguments(parser, out_help="report directory (default <dir>/<stem>.report/)")


def execute(args: argparse.Namespace) -> int:
    from workbench.report.html import render_report
    from workbench.study import fit_file
    from workbench.study.search.api import is_search

    start = time.perf_counter()
    if is_search(args.file) and fit_file.is_fit(read_study_toml(args.file)):
        return execute_fit(args, start)  # [search] use = "fit": the paper's readings
    if is_search(args.file):  # a [search] table: tune or stress (docs/search.md)
        from workbench.cli import search

        return search.execute(args)
    file = load_study(args.file)  # a bad file is one line before anything is checked or made
    out = args.out if args.out is not None else default_out(args.file)
    settings = settings_from_args(args, out=out, seeds_max=MAX_SEEDS)
    try:
        run = execute_study(
            file, settings, progress=progress_bar("study"), notify=notify, render=render_report
        )
    except RunsInterrupted as exc:
        print(interrupted_message(exc, settings.out / "data"), file=sys.stderr)
        return 1
    except StoreError as exc:  # damaged saved data: the advice is the study's, not compare's
        raise StoreError(for_owner(str(exc), str(settings.out))) from None
    statuses = run.outcome.rows.column("status")
    n_failed, n_div = statuses.count("failed"), statuses.count("diverged")
    print(
        f"study {run.study.name}: {len(run.outcome.tasks)} runs ({run.outcome.reused} reused, "
        f"{n_failed} failed, {n_div} diverged) in {time.perf_counter() - start:.1f} s -> "
        f"{settings.out / 'index.html'}"
    )
    print_per_seed(run.outcome.per_seed)
    dead = all_failed(run.outcome)
    if dead:
        print(f"error: every run of {', '.join(dead)} failed (see the report)", file=sys.stderr)
        return 1
    return 0


def execute_fit(args: argparse.Namespace, start: float) -> int:
    """A study file with [search] use = "fit": the paper's readings fitted to its tables."""
    from workbench.report.html import render_report
    from workbench.study import fit_file

    file = fit_file.load_fit_file(args.file)
    out = args.out if args.out is not None else default_out(args.file)
    settings = settings_from_args(args, out=out, seeds_max=MAX_SEEDS)
    try:
        run = fit_file.execute_fit(
            file, settings, progress=progress_bar("fit"), notify=notify, render=render_report
        )
    except RunsInterrupted as exc:
        print(interrupted_message(exc, settings.out / "data"), file=sys.stderr)
        return 1
    rows = run.outcome.rows.values()
    n_div = sum(1 for r in rows if r.get("status") == "diverged")
    n_failed = sum(1 for r in rows if r.get("status") == "failed")
    print(
        f"fit {file.name}: {len(run.outcome.tasks)} runs ({run.outcome.reused} reused, "
        f"{n_failed} failed, {n_div} diverged) in {time.perf_counter() - start:.1f} s -> "
        f"{settings.out / 'index.html'}"
    )
    print_per_seed(run.outcome.per_seed)
    return 0
