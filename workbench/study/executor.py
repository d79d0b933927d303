"""Where runs execute: in this process, a local process pool (`--jobs`), or a Dask cluster.

Every executor has one method, `imap(fn, items)`, yielding `(index, result)` as runs finish (in
any order); the caller orders results by run id, so the report is identical whatever the
executor or the number of workers. Runs are pure functions of (scenario, spec, seed).

Ctrl-C: pool workers ignore SIGINT (so an idle worker never dies with a traceback); the main
process catches KeyboardInterrupt, cancels what has not started and terminates the workers,
then re-raises so the CLI exits with status 130. A worker that dies (killed, out of memory)
breaks the pool: the compare stops with an error, and `--resume` continues from the runs saved.

A run past its deadline is stopped inside the worker (SIGALRM, see workbench.sim.runner); a
worker stuck where no signal reaches it (inside compiled code) is found by the main process,
which knows when each run started: past the deadline plus a grace, the pool is killed, that
run is recorded as failed (`on_timeout(item)`), and a fresh pool runs the rest. Workers die with
the compare process (PR_SET_PDEATHSIG on Linux, else a thread watching the parent's pid), so
killing the compare never leaves orphans computing.
"""

from __future__ import annotations

import collections
import ctypes
import multiprocessing
import os
import queue
import signal
import sys
import threading
import time
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from typing import Any, Protocol

from workbench.sim import interrupts

PR_SET_PDEATHSIG = 1  # linux/prctl.h
POLL_S = 0.5  # how often the main process checks run deadlines


def deadline_grace(deadline_s: float) -> float:
    """How long past its deadline a run may take before its worker is killed: the worker's own
    timer should have stopped it by then."""
    return 5.0 + 0.05 * deadline_s


class ExecutorError(RuntimeError):
    """The pool or cluster broke (not a controller's fault)."""


class Executor(Protocol):
    def imap(self, fn: Callable[[Any], Any], items: Sequence[Any]) -> Iterator[tuple[int, Any]]: ...


class SerialExecutor:
    """Runs in this process, in order (`--jobs 1`): simplest to debug."""

    def imap(self, fn: Callable[[Any], Any], items: Sequence[Any]) -> Iterator[tuple[int, Any]]:
        for i, item in enumerate(items):
            yield i, fn(item)


_starts: Any = None  # in a worker: the queue on which it announces each run's start


def _init_worker(parent: int, starts: Any) -> None:
    """Pool initializer: ignore Ctrl-C (the main process handles it), die with the parent."""
    global _starts
    _starts = starts
    interrupts.install(ignore=True)  # here every KeyboardInterrupt is a controller's
    _die_with_parent(parent)


def _die_with_parent(parent: int) -> None:
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        ok = sys.platform.startswith("linux") and libc.prctl(PR_SET_PDEATHSIG, signal.SIGKILL) == 0
    except (OSError, AttributeError):
        ok = False
    if not ok:
        threading.Thread(target=_watch_parent, args=(parent,), daemon=True).start()
    if os.getppid() != parent:  # the parent died before prctl took effect
        os._exit(1)


def _watch_parent(parent: int) -> None:
    while os.getppid() == parent:
        time.sleep(1.0)
    os._exit(1)


def _announced(fn: Callable[[Any], Any], i: int, item: Any) -> Any:
    """Run fn(item) in a worker, first telling the main process that run i starts now."""
    if _starts is not None:
        _starts.put((i, time.monotonic()))  # CLOCK_MONOTONIC: one clock for all processes
    return fn(item)


class ProcessExecutor:
    """A local pool of `jobs` worker processes (spawned: no inherited threads or state).

    With `deadline_s`, a run whose worker gives no answer within the deadline plus a grace is
    recorded as `on_timeout(item)` and its worker killed (with the pool, which is replaced)."""

    def __init__(
        self,
        jobs: int,
        deadline_s: float | None = None,
        on_timeout: Callable[[Any], Any] | None = None,
        size: Callable[[Any], int] | None = None,
    ) -> None:
        self.jobs = jobs
        self.deadline_s = deadline_s if on_timeout is not None else None
        self.on_timeout = on_timeout
        self.size = size  # runs in one item (a batch of seeds): its deadline is that many x

    def imap(self, fn: Callable[[Any], Any], items: Sequence[Any]) -> Iterator[tuple[int, Any]]:
        items = list(items)
        todo = collections.deque(range(len(items)))
        while todo:
            stuck = yield from self._one_pool(fn, items, todo)
            for i in stuck:
                yield i, self.on_timeout(items[i])  # type: ignore[misc]

    def _one_pool(
        self, fn: Callable[[Any], Any], items: list[Any], todo: collections.deque
    ) -> Iterator[tuple[int, Any]]:
        """Run from `todo` on a fresh pool until it is empty (returns []) or some runs are past
        their deadline (kills the pool, puts the others back on `todo`, returns the stuck)."""
        ctx = multiprocessing.get_context("spawn")
        starts = ctx.SimpleQueue() if self.deadline_s is not None else None
        pool = ProcessPoolExecutor(
            self.jobs, mp_context=ctx, initializer=_init_worker, initargs=(os.getpid(), starts)
        )
        pending: dict[Future, int] = {}
        started: dict[int, float] = {}

        def submit(i: int) -> None:
            # a pool whose workers died refuses new work at submit() as well as at result()
            try:
                pending[pool.submit(_announced, fn, i, items[i])] = i
            except BrokenProcessPool as exc:
                raise ExecutorError(f"a worker process died ({exc})") from None

        timeout = None if self.deadline_s is None else POLL_S
        try:
            while todo or pending:
                # keep at most 2 x jobs queued, so an interrupt loses little, memory stays flat
                while todo and len(pending) < 2 * self.jobs:
                    submit(todo.popleft())
                done, _ = wait(pending, timeout=timeout, return_when=FIRST_COMPLETED)
                for fut in done:
                    i = pending.pop(fut)
                    started.pop(i, None)
                    try:
                        result = fut.result()
                    except BrokenProcessPool as exc:
                        raise ExecutorError(f"a worker process died ({exc})") from None
                    yield i, result
                stuck = self._overdue(starts, started, set(pending.values()), items)
                if stuck:
                    todo.extendleft(sorted(set(pending.values()) - set(stuck), reverse=True))
                    _terminate(pool)
                    return stuck
        except BaseException:
            _terminate(pool)
            raise
        pool.shutdown(wait=True)
        return []

    def _overdue(
        self, starts: Any, started: dict[int, float], running: set[int], items: list[Any]
    ) -> list[int]:
        """Runs started longer ago than the deadline plus grace (by the workers' own clock)."""
        if self.deadline_s is None or starts is None:
            return []
        while not starts.empty():
            try:
                i, t0 = starts.get()
            except (EOFError, OSError, queue.Empty):
                break
            if i in running:
                started[i] = t0
        now = time.monotonic()
        overdue = []
        for i, t0 in started.items():
            deadline = self.deadline_s * (self.size(items[i]) if self.size else 1)
            if i in running and now - t0 > deadline + deadline_grace(deadline):
                overdue.append(i)
        return sorted(overdue)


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
    """Runs on a dask.distributed scheduler at `address` (workers need this package)."""

    def __init__(self, address: str) -> None:
        self.address = address

    def imap(self, fn: Callable[[Any], Any], items: Sequence[Any]) -> Iterator[tuple[int, Any]]:
        from distributed import Client, as_completed

        try:
            client = Client(self.address, timeout="10s")
        except (OSError, TimeoutError) as exc:
            raise ExecutorError(f"--scheduler={self.address!r}: cannot connect ({exc})") from None
        futures = []
        try:
            # pure=False: never let dask dedupe or cache by argument hash; we do our own caching
            futures = client.map(fn, list(items), pure=False)
            index = {f.key: i for i, f in enumerate(futures)}
            for fut in as_completed(futures):
                yield index[fut.key], fut.result()
        except BaseException:
            if futures:
                client.cancel(futures)
            raise
        finally:
            client.close()


def make_executor(
    kind: str,
    jobs: int | None,
    scheduler: str | None,
    on_timeout: Callable[[Any], Any] | None = None,
    deadline_s: float | None = None,
    size: Callable[[Any], int] | None = None,
) -> Executor:
    """`local` with jobs (default: one per core; 1 = in this process) or `dask`. With
    `deadline_s` and `on_timeout`, a pool worker stuck past a run's deadline is killed."""
    if kind == "dask":
        if not scheduler:
            raise ValueError("--executor dask needs --scheduler ADDRESS (e.g. tcp://host:8786)")
        return DaskExecutor(scheduler)
    jobs = jobs or os.cpu_count() or 1
    return SerialExecutor() if jobs == 1 else ProcessExecutor(jobs, deadline_s, on_timeout, size)
