"""A worker pool that lives as long as the search: trials come in small batches, and the
engine's local executor starts a fresh pool (a second or so of spawning) for every batch.

`imap` has the engine executor's protocol. Items run in this process when one job is asked
for (but items the engine isolates, a controller loaded from a file, go to one worker), else
on a pool of spawned processes kept between batches. When the pool breaks (a worker died) or
a batch goes past its deadline (the run deadline times the runs it holds), the pool is
stopped and that batch is run again by the engine's own executor, which records a dead or
stuck run as a failed row; then a new pool serves the next batch.
"""

from __future__ import annotations

import multiprocessing
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from typing import Any

from workbench.study.executor import Executor, _terminate

GRACE_S = 30.0


class SearchPool:
    """`jobs` spawned workers kept between calls; `fallback` runs a batch the pool could not."""

    def __init__(
        self,
        jobs: int,
        fallback: Executor,
        *,
        deadline_s: float | None = None,
        size: Callable[[Any], int] | None = None,
        isolate: Callable[[Any], bool] | None = None,
    ) -> None:
        self.jobs = jobs
        self.fallback = fallback
        self.deadline_s = deadline_s
        self.size = size
        self.isolate = isolate
        self._pool: ProcessPoolExecutor | None = None

    def _workers(self) -> ProcessPoolExecutor:
        if self._pool is None:
            ctx = multiprocessing.get_context("spawn")
            self._pool = ProcessPoolExecutor(self.jobs, mp_context=ctx)
        return self._pool

    def imap(self, fn: Callable[[Any], Any], items: Sequence[Any]) -> Iterator[tuple[int, Any]]:
        items = list(items)
        here = [i for i, it in enumerate(items) if self.jobs == 1 and not self._apart(it)]
        away = [i for i in range(len(items)) if i not in set(here)]
        done: set[int] = set()
        for i in here:
            yield i, fn(items[i])
        if not away:
            return
        pool = self._workers()
        pending: dict[Future, int] = {pool.submit(fn, items[i]): i for i in away}
        limit = self._limit([items[i] for i in away])
        try:
            while pending:
                finished, _ = wait(pending, timeout=limit, return_when=FIRST_COMPLETED)
                if not finished:
                    raise TimeoutError
                for fut in finished:
                    i = pending.pop(fut)
                    result = fut.result()
                    done.add(i)
                    yield i, result
        except (BrokenProcessPool, TimeoutError):
            self.close()
            rest = [i for i in away if i not in done]
            for j, result in self.fallback.imap(fn, [items[i] for i in rest]):
                yield rest[j], result
        except BaseException:
            self.close()
            raise

    def _apart(self, item: Any) -> bool:
        return bool(self.isolate is not None and self.isolate(item))

    def _limit(self, items: list[Any]) -> float | None:
        if self.deadline_s is None:
            return None
        runs = max((self.size(it) if self.size else 1) for it in items)
        return self.deadline_s * runs + GRACE_S

    def close(self) -> None:
        if self._pool is not None:
            _terminate(self._pool)
            self._pool = None
