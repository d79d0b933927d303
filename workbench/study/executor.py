"""Where runs execute: in this process, a local process pool (`--jobs`), or a Dask cluster.

Every executor has one method, `imap(fn, items)`, yielding `(index, result)` as runs finish (in
any order); the caller orders results by run id, so the report is identical whatever the
executor or the number of workers. Runs are pure functions of (scenario, spec, seed).

Ctrl-C: pool workers ignore SIGINT (so an idle worker never dies with a traceback); the main
process catches KeyboardInterrupt, cancels what has not started and terminates the workers,
then re-raises so the CLI exits with status 130. A worker that dies (killed, out of memory)
breaks the pool: the compare stops with an error, and `--resume` continues from the runs saved.
"""

from __future__ import annotations

import multiprocessing
import os
import signal
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from typing import Any, Protocol


class ExecutorError(RuntimeError):
    """The pool or cluster broke (not a controller's fault)."""


class Executor(Protocol):
    def imap(self, fn: Callable[[Any], Any], items: Sequence[Any]) -> Iterator[tuple[int, Any]]: ...


class SerialExecutor:
    """Runs in this process, in order (`--jobs 1`): simplest to debug."""

    def imap(self, fn: Callable[[Any], Any], items: Sequence[Any]) -> Iterator[tuple[int, Any]]:
        for i, item in enumerate(items):
            yield i, fn(item)


def _ignore_sigint() -> None:
    signal.signal(signal.SIGINT, signal.SIG_IGN)


class ProcessExecutor:
    """A local pool of `jobs` worker processes (spawned: no inherited threads or state)."""

    def __init__(self, jobs: int) -> None:
        self.jobs = jobs

    def imap(self, fn: Callable[[Any], Any], items: Sequence[Any]) -> Iterator[tuple[int, Any]]:
        ctx = multiprocessing.get_context("spawn")
        pool = ProcessPoolExecutor(self.jobs, mp_context=ctx, initializer=_ignore_sigint)
        pending: dict[Future, int] = {}

        def submit(i: int, item: Any) -> None:
            # a pool whose workers died refuses new work at submit() as well as at result()
            try:
                pending[pool.submit(fn, item)] = i
            except BrokenProcessPool as exc:
                raise ExecutorError(f"a worker process died ({exc})") from None

        try:
            # keep at most 2 x jobs queued, so an interrupt loses little and memory stays flat
            it = iter(enumerate(items))
            for i, item in it:
                submit(i, item)
                if len(pending) >= 2 * self.jobs:
                    break
            while pending:
                done, _ = wait(pending, return_when=FIRST_COMPLETED)
                for fut in done:
                    i = pending.pop(fut)
                    try:
                        result = fut.result()
                    except BrokenProcessPool as exc:
                        raise ExecutorError(f"a worker process died ({exc})") from None
                    yield i, result
                    nxt = next(it, None)
                    if nxt is not None:
                        submit(*nxt)
        except BaseException:
            _terminate(pool)
            raise
        pool.shutdown(wait=True)


def _terminate(pool: ProcessPoolExecutor) -> None:
    """Stop now: cancel queued work and end the worker processes (3.11 has no public API)."""
    processes = list(getattr(pool, "_processes", {}).values())
    pool.shutdown(wait=False, cancel_futures=True)
    for proc in processes:
        if proc.is_alive():
            proc.terminate()
    for proc in processes:
        proc.join(timeout=5)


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


def make_executor(kind: str, jobs: int | None, scheduler: str | None) -> Executor:
    """`local` with jobs (default: one per core; 1 = in this process) or `dask`."""
    if kind == "dask":
        if not scheduler:
            raise ValueError("--executor dask needs --scheduler ADDRESS (e.g. tcp://host:8786)")
        return DaskExecutor(scheduler)
    jobs = jobs or os.cpu_count() or 1
    return SerialExecutor() if jobs == 1 else ProcessExecutor(jobs)
