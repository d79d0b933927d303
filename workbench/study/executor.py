"""Where runs execute: in this process, a local process pool (`--jobs`), or a Dask cluster.

Every executor has one method, `imap(fn, items)`, yielding `(index, result)` as runs finish (in
any order); the caller orders results by run id, so the report is identical whatever the
executor or the number of workers. Runs are pure functions of (scenario, spec, seed).

Ctrl-C: pool workers ignore SIGINT (so an idle worker never dies with a traceback); the main
process catches KeyboardInterrupt, cancels what has not started and terminates the workers,
then re-raises so the CLI exits with status 130.

A worker that dies (a controller's `os._exit`, a crash in compiled code, the out-of-memory
killer) breaks the pool with every run in flight. With `on_death`, the work goes on: the runs
that had not started are queued again; those that had (each worker announces a start on the
`starts` queue) are run again one at a time in a fresh one-worker pool, where a run whose
worker dies again is the culprit and is recorded as `on_death(item, reason)` (a failed row),
while the innocent ones give their results; then a fresh pool runs the rest. A pool that breaks
before any run started is an ExecutorError: the compare stops, `--resume` continues.

`--jobs 1` runs in this process, except the items `isolate(item)` picks (a controller that is
not built-in): those run in a one-worker pool, so the same holds for them (a run that ends its
process, or hangs where no signal reaches it, fails alone) while built-in runs pay nothing.

A run past its deadline is stopped inside the worker (SIGALRM, see workbench.sim.runner); a
worker stuck where no signal reaches it (inside compiled code) is found by the main process,
which knows when each run started: past the deadline plus a grace, the pool is killed, that
run is recorded as failed (`on_timeout(item)`), and a fresh pool runs the rest. Workers die with
the compare process (PR_SET_PDEATHSIG on Linux, else a thread watching the parent's pid), so
killing the compare never leaves orphans computing.
"""

from __future__ import annotations

import collections
import contextlib
import multiprocessing
import os
import queue
import threading
import time
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import FIRST_COMPLETED, CancelledError, Future, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass, field
from typing import Any, Protocol

from workbench.sim import interrupts
from workbench.sim.isolation import (
    check_main_guard,
    deadline_grace,
    die_with_parent,
    exit_text,
    stdout_to_stderr,
)

POLL_S = 0.5  # how often the main process checks run deadlines

__all__ = [
    "DaskExecutor",
    "Executor",
    "ExecutorError",
    "ProcessExecutor",
    "SerialExecutor",
    "deadline_grace",
    "make_executor",
]


class ExecutorError(RuntimeError):
    """The pool or cluster broke (not a controller's fault)."""


class Executor(Protocol):
    def imap(self, fn: Callable[[Any], Any], items: Sequence[Any]) -> Iterator[tuple[int, Any]]: ...


class SerialExecutor:
    """Runs in this process, in order (`--jobs 1`): simplest to debug. Items that `isolate`
    picks run afterwards on `apart` (a one-worker ProcessExecutor: module doc)."""

    def __init__(
        self, isolate: Callable[[Any], bool] | None = None, apart: Executor | None = None
    ) -> None:
        self.isolate = isolate if apart is not None else None
        self.apart = apart

    def imap(self, fn: Callable[[Any], Any], items: Sequence[Any]) -> Iterator[tuple[int, Any]]:
        items = list(items)
        away = [i for i, item in enumerate(items) if self.isolate and self.isolate(item)]
        moved = set(away)
        for i, item in enumerate(items):
            if i not in moved:
                yield i, fn(item)
        if away and self.apart is not None:
            for j, result in self.apart.imap(fn, [items[i] for i in away]):
                yield away[j], result


_starts: Any = None  # in a worker: the queue on which it announces each run's start


def _init_worker(parent: int, starts: Any) -> None:
    """Pool initializer: ignore Ctrl-C (the main process handles it), die with the parent."""
    global _starts
    _starts = starts
    interrupts.install(ignore=True)  # here every KeyboardInterrupt is a controller's
    die_with_parent(parent)
    stdout_to_stderr()  # a controller's prints never mix into the tool's stdout


def _announced(fn: Callable[[Any], Any], i: int, item: Any) -> Any:
    """Run fn(item) in a worker, first telling the main process that run i starts now."""
    if _starts is not None:
        _starts.put((i, time.monotonic()))  # CLOCK_MONOTONIC: one clock for all processes
    return fn(item)


@dataclass
class _Ended:
    """Why a pool was given up: runs past their deadline (`stuck`), or the pool broke (a worker
    died) with `started` runs in flight, the first `exitcode` a dead worker left."""

    stuck: list[int] = field(default_factory=list)
    started: list[int] = field(default_factory=list)
    exitcode: int | None = None


class ProcessExecutor:
    """A local pool of `jobs` worker processes (spawned: no inherited threads or state).

    With `deadline_s`, a run whose worker gives no answer within the deadline plus a grace is
    recorded as `on_timeout(item)` and its worker killed (with the pool, which is replaced).
    With `on_death`, a worker that dies does not stop the work: the runs in flight then (the
    workers announce each start) are run again one at a time in a fresh one-worker pool, and
    one whose worker dies there too is recorded as `on_death(item, reason)`; the others give
    their results as usual. Without it, a dead worker is an ExecutorError."""

    def __init__(
        self,
        jobs: int,
        deadline_s: float | None = None,
        on_timeout: Callable[[Any], Any] | None = None,
        size: Callable[[Any], int] | None = None,
        on_death: Callable[[Any, str], Any] | None = None,
    ) -> None:
        self.jobs = jobs
        self.deadline_s = deadline_s if on_timeout is not None else None
        self.on_timeout = on_timeout
        self.size = size  # runs in one item (a batch of seeds): its deadline is that many x
        self.on_death = on_death

    def imap(self, fn: Callable[[Any], Any], items: Sequence[Any]) -> Iterator[tuple[int, Any]]:
        check_main_guard("worker processes (jobs > 1, or a controller that is not built-in)")
        items = list(items)
        todo = collections.deque(range(len(items)))
        suspects: collections.deque = collections.deque()  # in flight when a worker died
        while todo or suspects:
            alone = bool(suspects)
            ended = yield from self._one_pool(fn, items, suspects if alone else todo, alone)
            for i in ended.stuck:
                yield i, self.on_timeout(items[i])  # type: ignore[misc]
            if not alone:
                suspects.extend(ended.started)
                continue
            for i in ended.started:  # alone in its pool: this run killed its worker
                reason = f"the worker process died ({exit_text(ended.exitcode)}) during this run"
                yield i, self.on_death(items[i], reason)  # type: ignore[misc]

    def _one_pool(
        self, fn: Callable[[Any], Any], items: list[Any], todo: collections.deque, alone: bool
    ) -> Iterator[tuple[int, Any]]:
        """Run from `todo` on a fresh pool (of one worker, one run at a time, when `alone`)
        until it is empty, or runs are past their deadline, or a worker died: then the pool
        is stopped, the runs that had not started go back on `todo`, and the rest is returned
        (`_Ended`)."""
        ctx = multiprocessing.get_context("spawn")
        starts = ctx.SimpleQueue()
        jobs = 1 if alone else self.jobs
        pool = ProcessPoolExecutor(
            jobs, mp_context=ctx, initializer=_init_worker, initargs=(os.getpid(), starts)
        )
        processes = pool._processes  # the same dict the pool fills (kept: shutdown drops it)
        pending: dict[Future, int] = {}
        started: dict[int, float] = {}
        timeout = None if self.deadline_s is None else POLL_S
        try:
            while todo or pending:
                # at most 2 x jobs queued, so an interrupt loses little, memory stays flat
                while todo and len(pending) < (1 if alone else 2 * jobs):
                    i = todo.popleft()
                    try:  # a pool whose worker died refuses new work as well as results
                        pending[pool.submit(_announced, fn, i, items[i])] = i
                    except BrokenProcessPool as exc:
                        todo.appendleft(i)
                        return self._broken(exc, pool, processes, starts, started, pending, todo)
                done, _ = wait(pending, timeout=timeout, return_when=FIRST_COMPLETED)
                broken = None
                for fut in done:
                    try:
                        result = fut.result()
                    except BrokenProcessPool as exc:
                        broken = exc
                        continue
                    i = pending.pop(fut)
                    started.pop(i, None)
                    yield i, result
                if broken is not None:
                    return self._broken(broken, pool, processes, starts, started, pending, todo)
                _read_starts(starts, started, set(pending.values()))
                stuck = self._overdue(started, set(pending.values()), items)
                if stuck:
                    todo.extendleft(sorted(set(pending.values()) - set(stuck), reverse=True))
                    _terminate(pool)
                    return _Ended(stuck=stuck)
        except BaseException:
            _terminate(pool)
            raise
        pool.shutdown(wait=True)
        return _Ended()

    def _broken(
        self,
        exc: BaseException,
        pool: ProcessPoolExecutor,
        processes: dict,
        starts: Any,
        started: dict[int, float],
        pending: dict[Future, int],
        todo: collections.deque,
    ) -> _Ended:
        """A worker died: which runs in flight had started (suspects), which go back on todo."""
        if self.on_death is None:
            _terminate(pool)
            raise ExecutorError(f"a worker process died ({exc})")
        lost = set(pending.values())
        _terminate(pool)
        _read_starts(starts, started, lost)
        suspects = sorted(i for i in lost if i in started)
        todo.extendleft(sorted(lost - set(suspects), reverse=True))
        if not suspects:  # it died before any run started: not a run's doing
            raise ExecutorError(f"a worker process died before its run started ({exc})")
        codes = [p.exitcode for p in processes.values() if p.exitcode is not None]
        return _Ended(started=suspects, exitcode=codes[0] if codes else None)

    def _overdue(self, started: dict[int, float], running: set[int], items: list[Any]) -> list[int]:
        """Runs started longer ago than the deadline plus grace (by the workers' own clock)."""
        if self.deadline_s is None:
            return []
        now = time.monotonic()
        overdue = []
        for i, t0 in started.items():
            deadline = self.deadline_s * (self.size(items[i]) if self.size else 1)
            if i in running and now - t0 > deadline + deadline_grace(deadline):
                overdue.append(i)
        return sorted(overdue)


def _read_starts(starts: Any, started: dict[int, float], running: set[int]) -> None:
    """The start announcements so far, of the runs still running."""
    while not starts.empty():
        try:
            i, t0 = starts.get()
        except (EOFError, OSError, queue.Empty):
            break
        if i in running:
            started[i] = t0


def _terminate(pool: ProcessPoolExecutor) -> None:
    """Stop now: cancel queued work and end the worker processes (3.11 has no public API)."""
    processes = list((getattr(pool, "_processes", None) or {}).values())
    # the pool's manager thread closes its wake-up pipe as it ends; left running, it races
    # concurrent.futures' exit hook, which writes to that pipe (a stray "Bad file descriptor"
    # traceback after the compare's own message), so it is waited for below. Taken before
    # shutdown(wait=False), which drops the pool's reference to it.
    manager = getattr(pool, "_executor_manager_thread", None)
    pool.shutdown(wait=False, cancel_futures=True)
    for proc in processes:
        if proc.is_alive():
            proc.terminate()
    for proc in processes:
        proc.join(timeout=5)
    if manager is not None:  # (a thread that has already ended returns at once)
        manager.join(timeout=10)


class DaskExecutor:
    """Runs on a dask.distributed scheduler at `address` (workers need this package). What the
    user sees when the cluster misbehaves: workbench.study.dask_support. `size(item)` is the
    number of runs in an item, for the line that says runs are waiting for workers."""

    def __init__(
        self,
        address: str,
        on_death: Callable[[Any, str], Any] | None = None,
        size: Callable[[Any], int] | None = None,
    ) -> None:
        self.address = address
        self.on_death = on_death
        self.size = size

    def imap(self, fn: Callable[[Any], Any], items: Sequence[Any]) -> Iterator[tuple[int, Any]]:
        from distributed import Client, KilledWorker, as_completed
        from distributed.comm.core import CommClosedError

        from workbench.study.dask_support import close_client, watch_workers

        items = list(items)
        try:
            client = Client(self.address, timeout="10s")
        except Exception as exc:  # noqa: BLE001 - refused, timed out, wrong protocol ...
            raise ExecutorError(f"--scheduler={self.address!r}: cannot connect ({exc})") from None
        left = [sum(self.size(item) if self.size else 1 for item in items)]
        stop = threading.Event()
        watcher = threading.Thread(
            target=watch_workers, args=(client, self.address, stop, left), daemon=True
        )
        futures: list[Any] = []
        lost = False
        try:
            # pure=False: never let dask dedupe or cache by argument hash; we do our own caching
            futures = client.map(fn, items, pure=False)
            index = {f.key: i for i, f in enumerate(futures)}
            watcher.start()
            for fut in as_completed(futures):
                i = index[fut.key]
                try:
                    result = fut.result()
                except KilledWorker as exc:
                    if self.on_death is None:
                        raise ExecutorError(
                            f"the Dask workers running a task died ({exc})"
                        ) from None
                    why = "the worker process died during this run (on every Dask worker tried)"
                    result = self.on_death(items[i], why)
                left[0] -= self.size(items[i]) if self.size else 1
                yield i, result
        except (CancelledError, CommClosedError) as exc:  # the scheduler went away
            lost = True
            why = getattr(exc, "reason", "") or "the connection closed"
            raise ExecutorError(
                f"lost the Dask scheduler at {self.address} ({type(exc).__name__}: {why})"
            ) from None
        except BaseException:
            if futures and not lost:
                with contextlib.suppress(Exception):
                    client.cancel(futures)
            raise
        finally:
            stop.set()
            if watcher.is_alive():
                watcher.join(timeout=1.0)
            close_client(client, quiet=lost)


def make_executor(
    kind: str,
    jobs: int | None,
    scheduler: str | None,
    on_timeout: Callable[[Any], Any] | None = None,
    deadline_s: float | None = None,
    size: Callable[[Any], int] | None = None,
    on_death: Callable[[Any, str], Any] | None = None,
    isolate: Callable[[Any], bool] | None = None,
) -> Executor:
    """`local` with jobs (default: one per core; 1 = in this process, but for the items
    `isolate` picks) or `dask` (a bad scheduler address is a ValueError, before any run). With
    `deadline_s` and `on_timeout`, a pool worker stuck past a run's deadline is killed; with
    `on_death`, a run that kills its worker is recorded as failed (module doc)."""
    if kind == "dask":
        from workbench.study.dask_support import check_scheduler_address

        if not scheduler:
            raise ValueError("--executor dask needs --scheduler ADDRESS (e.g. tcp://host:8786)")
        check_scheduler_address(scheduler)
        return DaskExecutor(scheduler, on_death=on_death, size=size)
    jobs = jobs or os.cpu_count() or 1
    if jobs > 1:
        return ProcessExecutor(jobs, deadline_s, on_timeout, size, on_death)
    apart = ProcessExecutor(1, deadline_s, on_timeout, size, on_death) if isolate else None
    return SerialExecutor(isolate, apart)
