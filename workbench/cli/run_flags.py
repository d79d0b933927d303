"""The engine's flags, declared once for every command that runs cells (`compare`, `study`).

Each flag is a field of `workbench.study.settings.RunSettings` and is checked there, by the
same function the Python API calls, so `--jobs`, `--run-deadline-s` and the rest mean one thing
and allow one range everywhere. A command adds its own flags beside these.
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from collections.abc import Callable
from typing import Any

from workbench.study.settings import (
    CONFIRM_RUNS,
    DEFAULT_RUN_DEADLINE_S,
    RunSettings,
    run_settings,
)


def add_run_arguments(parser: argparse.ArgumentParser, *, out_help: str) -> None:
    parser.add_argument("--seeds", type=int, default=None, help="Monte Carlo seeds 0..N-1")
    parser.add_argument(
        "--quick", action="store_true", default=None, help="2 seeds, shortened runs"
    )
    parser.add_argument("--jobs", type=int, default=None, help="worker processes (default: cores)")
    parser.add_argument("--out", default=None, help=out_help)
    parser.add_argument("--resume", action="store_true", help="reuse finished runs in OUT/data")
    parser.add_argument(
        "--force",
        action="store_true",
        help="replace OUT even if it holds a different report (default: refuse)",
    )
    parser.add_argument(
        "--yes",
        action="store_true",
        help=f"start even with more than {CONFIRM_RUNS} runs to simulate (default: refuse)",
    )
    parser.add_argument("--step-budget-ms", type=float, default=None, help="per-step time limit")
    parser.add_argument(
        "--run-deadline-s",
        type=float,
        default=None,
        help="a run still going after this many seconds is stopped and recorded as failed "
        f"(default {DEFAULT_RUN_DEADLINE_S:g})",
    )
    parser.add_argument("--executor", choices=("local", "dask"), default="local")
    parser.add_argument("--scheduler", default=None, help="dask scheduler address")
    parser.add_argument(
        "--no-timing", action="store_true", help="skip the serial timing pass (no compute times)"
    )
    parser.add_argument(
        "--timing-reps",
        type=int,
        default=3,
        help="timed runs per timed cell, one per seed (default 3)",
    )
    parser.add_argument(
        "--no-batch",
        action="store_true",
        help="run every seed on its own (default: the seeds of a cell whose controller has a "
        "batch version run as one vectorised batch; same numbers, faster)",
    )


def settings_from_args(
    args: argparse.Namespace, *, out: Any, seeds_max: int, defaults: dict[str, Any] | None = None
) -> RunSettings:
    """The settings the flags ask for; `defaults` (e.g. a compare config file) fill what the
    command line leaves unset. Checked by `run_settings`, naming the flag."""
    given = defaults or {}

    def pick(key: str) -> Any:
        value = getattr(args, key)
        return value if value is not None else given.get(key)

    return run_settings(
        out=out,
        seeds=pick("seeds"),
        seeds_max=seeds_max,
        quick=bool(pick("quick") or False),
        jobs=pick("jobs"),
        executor=args.executor,
        scheduler=args.scheduler,
        run_deadline_s=pick("run_deadline_s"),
        step_budget_ms=pick("step_budget_ms"),
        batch=not args.no_batch,
        timing_reps=None if args.no_timing else args.timing_reps,
        resume=args.resume,
        force=args.force,
        yes=args.yes,
        cli=True,
    )


def notify(text: str) -> None:
    """A note from the engine (e.g. a report replaced with --force), on stderr."""
    print(f"note: {text}", file=sys.stderr)


def interrupted_message(exc: Any, out: Any) -> str:
    if not exc.saved:  # nothing to resume from (DIR may not even exist)
        return f"error: {exc}; no run had finished, so nothing was saved"
    return (
        f"error: {exc}; {exc.saved} finished runs are saved in {out}: rerun with --resume to "
        "continue"
    )


class LineProgress:
    """Progress for a log (stderr not a terminal: CI, nohup): one line every 10 % of the runs
    or every `interval_s` seconds, whichever comes first; nothing for an empty plan."""

    def __init__(
        self,
        total: int,
        stream: Any,
        interval_s: float = 30.0,
        clock: Callable[[], float] = time.monotonic,
        label: str = "compare",
    ) -> None:
        self.total, self.stream, self.interval_s, self.clock = total, stream, interval_s, clock
        self.label = label
        self.done = 0
        self.start = self.last = clock()
        self.next_tenth = 1
        self.first: tuple[float, int] | None = None  # (time, runs done) at the first result

    def update(self, n: int = 1) -> None:
        self.done += n
        now = self.clock()
        if self.first is None:
            self.first = (now, self.done)
        tenth = self.done * 10 // max(1, self.total)
        if tenth >= self.next_tenth or now - self.last >= self.interval_s:
            self.next_tenth = tenth + 1
            self.last = now
            self._line(now)

    def _line(self, now: float) -> None:
        elapsed = now - self.start
        pct = 100.0 * self.done / max(1, self.total)
        left = self.remaining_s(now)
        eta = f", ~{left:.0f} s left" if math.isfinite(left) else ""
        print(
            f"{self.label}: {self.done}/{self.total} runs ({pct:.0f}%), {elapsed:.0f} s{eta}",
            file=self.stream,
            flush=True,
        )

    def remaining_s(self, now: float) -> float:
        """Time left at the pace since the first result: the start-up before it (worker
        processes, compiling) is paid once and would inflate a per-run pace many times over."""
        if self.first is None or self.done <= self.first[1]:
            return math.nan
        pace = (now - self.first[0]) / (self.done - self.first[1])
        return pace * (self.total - self.done)

    def close(self) -> None:
        pass


def progress_bar(label: str) -> Callable[[int], Any]:
    """tqdm on stderr when it is a terminal; otherwise one plain line every 10 % or 30 s,
    each starting with `label` (the command)."""

    def make(total: int) -> Any:
        if not sys.stderr.isatty():
            return LineProgress(total, sys.stderr, label=label) if total else None
        from tqdm import tqdm

        return tqdm(total=total, file=sys.stderr, unit="run", dynamic_ncols=True, desc=label)

    return make


def print_per_seed(per_seed: dict[str, str]) -> None:
    """The controllers whose seeds ran one by one, not as a batch, and why (same numbers)."""
    by_reason: dict[str, list[str]] = {}
    for label, reason in per_seed.items():
        by_reason.setdefault(reason, []).append(label)
    for reason, labels in by_reason.items():
        print(f"  per seed, not batched: {', '.join(labels)} ({reason})")
