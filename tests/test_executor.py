"""The process pool turns every way a broken pool shows itself into the tool's own error."""

from __future__ import annotations

from concurrent.futures import ProcessPoolExecutor
from concurrent.futures.process import BrokenProcessPool

import pytest

from workbench.study.executor import ExecutorError, ProcessExecutor


def _square(x: int) -> int:
    return x * x


def test_submit_on_a_broken_pool_is_an_executor_error(monkeypatch) -> None:
    """Workers killed between two results: the next submit() raises BrokenProcessPool."""
    real_submit = ProcessPoolExecutor.submit
    calls = {"n": 0}

    def submit(self, fn, *args, **kwargs):
        calls["n"] += 1
        if calls["n"] > 4:  # the first 2 x jobs go through, the refill finds the pool broken
            raise BrokenProcessPool("A child process terminated abruptly")
        return real_submit(self, fn, *args, **kwargs)

    monkeypatch.setattr(ProcessPoolExecutor, "submit", submit)
    results = []
    with pytest.raises(ExecutorError, match="a worker process died"):
        for _, value in ProcessExecutor(2).imap(_square, list(range(10))):
            results.append(value)
    assert len(results) >= 1  # what finished before the break was delivered


def test_pool_delivers_every_result() -> None:
    out = dict(ProcessExecutor(2).imap(_square, list(range(7))))
    assert out == {i: i * i for i in range(7)}


def test_stopping_a_pool_waits_for_its_manager_thread() -> None:
    """concurrent.futures' exit hook writes to the pool manager thread's wake-up pipe, which
    that thread closes as it ends: stopping a pool (a worker died, Ctrl-C, a deadline) must
    wait for the thread, or the exit can print an 'OSError: Bad file descriptor' traceback
    after the tool's message. shutdown(wait=False) drops the pool's reference to the thread,
    so it has to be taken before."""
    import multiprocessing

    from workbench.study.executor import _terminate

    pool = ProcessPoolExecutor(2, mp_context=multiprocessing.get_context("spawn"))
    assert pool.submit(_square, 3).result() == 9
    manager = pool._executor_manager_thread
    joined = []
    real_join = manager.join

    def join(timeout=None):
        joined.append(timeout)
        real_join(timeout)

    manager.join = join
    _terminate(pool)
    assert joined, "the manager thread was not waited for"
    assert not manager.is_alive()
