"""Files the workbench writes get the mode `open()` would give them (0o666 less the umask):
atomic writes start from a 0600 temporary file, which ignored the umask both ways."""

from __future__ import annotations

import os
import stat
from pathlib import Path

import pytest

from workbench.sim.filemode import new_file_mode, umask
from workbench.study.store.files import atomic_write_text


@pytest.fixture(params=[0o002, 0o022, 0o077])
def mask(request):
    old = os.umask(request.param)
    try:
        yield request.param
    finally:
        os.umask(old)


def _mode(path: Path) -> int:
    return stat.S_IMODE(path.stat().st_mode)


def test_the_umask_is_read_without_changing_it(mask: int) -> None:
    assert umask() == mask and new_file_mode() == 0o666 & ~mask
    assert os.umask(mask) == mask  # still what the test set


def test_report_files_and_saved_traces_follow_the_umask(mask: int, tmp_path: Path) -> None:
    import workbench

    atomic_write_text(tmp_path / "index.html", "<p>report</p>")
    assert _mode(tmp_path / "index.html") == 0o666 & ~mask
    short = workbench.load_scenario("noise-free", duration=0.5, steady_start=0.25)
    trace = workbench.run(short, "tdc", seed=0)
    trace.save(tmp_path / "t.npz")
    trace.to_csv(tmp_path / "t.csv")
    assert _mode(tmp_path / "t.npz") == _mode(tmp_path / "t.csv") == 0o666 & ~mask
