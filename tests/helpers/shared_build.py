"""One build for the whole test run, shared by the pytest-xdist workers: the first worker to
ask builds it under a file lock in the run's common temporary directory; every other worker
waits on the lock and reads the finished result."""

from __future__ import annotations

import fcntl
import os
import shutil
from collections.abc import Callable
from pathlib import Path

import pytest

DONE = ".built"  # written last: a directory without it is a build that did not finish


def run_root(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The temporary directory of this test run that every worker shares: the parent of the
    workers' own base directories under xdist, the base directory itself without it."""
    base = tmp_path_factory.getbasetemp()
    return base.parent if os.environ.get("PYTEST_XDIST_WORKER") else base


def built_once(
    tmp_path_factory: pytest.TempPathFactory, name: str, build: Callable[[Path], None]
) -> Path:
    """`build(directory)` once per test run (once over all workers), returning `directory`.
    A build that raised leaves no marker, so the next worker to ask builds it again (and
    fails the same way): no worker reads half a build."""
    root = run_root(tmp_path_factory) / f"shared-{name}"
    root.mkdir(parents=True, exist_ok=True)
    out = root / "build"
    with open(root / "lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        try:
            if not (root / DONE).is_file():
                shutil.rmtree(out, ignore_errors=True)
                out.mkdir()
                build(out)
                (root / DONE).write_text("ok\n")
        finally:
            fcntl.flock(lock, fcntl.LOCK_UN)
    return out
