"""`python -m workbench study FILE.toml` for a file with a `[search]` table: tune or stress
by search (format: docs/search.md). Same run flags as any study; `--resume` continues a search
that was interrupted (Ctrl-C, SIGKILL, a restart) with the same trials."""

from __future__ import annotations

import argparse
import sys
import time

from workbench.cli.run_flags import (
    interrupted_message,
    notify,
    print_per_seed,
    progress_bar,
    settings_from_args,
)
from workbench.study.api import default_out
from workbench.study.engine import RunsInterrupted
from workbench.study.search.api import load_search
from workbench.study.search.run import execute_search
from workbench.study.studyfile import MAX_SEEDS


def execute(args: argparse.Namespace) -> int:
    from workbench.report.html import render_report

    start = time.perf_counter()
    file = load_search(args.file)
    out = args.out if args.out is not None else default_out(args.file)
    settings = settings_from_args(args, out=out, seeds_max=MAX_SEEDS)
    studies = len(file.search.spaces)
    bar = progress_bar("search trials")(file.search.trials * studies)
    try:
        run = execute_search(
            file,
            settings,
            notify=notify,
            on_round=None if bar is None else bar.update,
            render=render_report,
        )
    except RunsInterrupted as exc:
        print(interrupted_message(exc, settings.out / "data"), file=sys.stderr)
        return 1
    finally:
        if bar is not None:
            bar.close()
    meta = run.study.meta
    print(
        f"search {run.study.name} ({meta['use']}): {len(run.outcome.tasks)} runs "
        f"({meta['simulated']} simulated, {meta['reused']} reused) in "
        f"{time.perf_counter() - start:.1f} s -> {settings.out / 'index.html'}"
    )
    print(summary(meta))
    print_per_seed(meta["per_seed"])
    return 0


def summary(meta: dict) -> str:
    """The answer in a line or two: best points (tune) or the worst case (stress)."""
    from workbench.study.search.space import describe

    if meta["use"] == "tune":
        lines = []
        for c in meta["controllers"]:
            best = c["best"]
            point = (
                "no finished trial"
                if best is None
                else (
                    f"best trial {best['trial']}: {describe(best['point'])} -> {best['value']:.4g}"
                )
            )
            lines.append(f"  {c['controller']}: {point}")
        return "\n".join(lines)
    worst = meta.get("worst")
    if worst is None:
        return "  no finished trial"
    verdict = (
        ""
        if meta["falsified"] is None
        else (" FALSIFIES the bound" if meta["falsified"] else " (within the bound)")
    )
    return (
        f"  worst case: trial {worst['trial']}, {describe(worst['point'])}, seed {worst['seed']}"
        f" -> {meta['worst_value']:.4g}{verdict}; reproduce: {meta['scenario_file']}"
    )
