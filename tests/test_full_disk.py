"""A full disk (or a spent quota) while a study writes its results: one line saying the device
is full and how many runs are saved, exit 1, never a traceback or "damaged"; after space is
freed, `--resume` reuses every run saved before."""

from __future__ import annotations

import errno
import sqlite3
from pathlib import Path

import pytest

import workbench.report.html as html_mod
from tests.helpers.cli import run_cli
from workbench.study.store import database as database_mod
from workbench.study.store import sql as sql_mod
from workbench.study.store.space import out_of_space

STUDY = """
title = "tiny"
seeds = 2
[[scenario]]
label = "a"
base = "paper-case1"
duration = 1.0
steady_start = 0.5
[[controller]]
label = "TDC"
name = "tdc"
"""


def _study(tmp_path: Path) -> tuple[list[str], Path]:
    path = tmp_path / "tiny.toml"
    path.write_text(STUDY)
    out = tmp_path / "out"
    return ["study", str(path), "--no-timing", "--jobs", "1", "--no-batch", "--out", str(out)], out


def _last_line(err: str) -> str:
    assert "Traceback" not in err, err
    return err.strip().splitlines()[-1]


def test_a_full_disk_while_runs_are_saved_is_one_line_and_resume_keeps_them(
    tmp_path: Path, monkeypatch
) -> None:
    argv, out = _study(tmp_path)
    real = database_mod.ResultStore.save_results
    calls = []

    def fills_up(self, results):
        calls.append(len(results))
        if len(calls) > 1:
            raise sqlite3.OperationalError("database or disk is full")
        return real(self, results)

    with monkeypatch.context() as m:
        m.setattr(database_mod.ResultStore, "save_results", fills_up)
        rc, _, err = run_cli(argv)
    line = _last_line(err)
    assert rc == 1, err
    assert "no space left on the device" in line and "results.sqlite" in line
    assert "1 finished runs are saved" in line and "--resume" in line
    assert "damaged" not in line
    rc, stdout, err = run_cli([*argv, "--resume"])
    assert rc == 0, err
    assert "(1 reused" in stdout


def test_a_full_disk_while_the_report_is_written_keeps_every_run(
    tmp_path: Path, monkeypatch
) -> None:
    argv, out = _study(tmp_path)

    def full(*args, **kwargs):
        raise OSError(errno.ENOSPC, "No space left on device", str(out / "index.html"))

    with monkeypatch.context() as m:
        m.setattr(html_mod, "render_report", full)
        rc, _, err = run_cli(argv)
    line = _last_line(err)
    assert rc == 1, err
    assert "no space left on the device (No space left on device)" in line
    rc, stdout, err = run_cli([*argv, "--resume"])
    assert rc == 0, err
    assert "(4 reused" in stdout, stdout
    assert (out / "index.html").is_file()


def test_a_database_that_cannot_be_made_on_a_full_disk_is_not_called_damaged(
    tmp_path: Path, monkeypatch
) -> None:
    argv, _ = _study(tmp_path)

    def full(path):
        raise sqlite3.OperationalError("database or disk is full")

    monkeypatch.setattr(sql_mod, "_create_whole", full)
    rc, _, err = run_cli(argv)
    line = _last_line(err)
    assert rc != 0 and "no space left on the device" in line and "damaged" not in line


@pytest.mark.parametrize(
    ("exc", "full"),
    [
        (OSError(errno.ENOSPC, "No space left on device"), True),
        (OSError(errno.EDQUOT, "Disk quota exceeded"), True),
        (OSError(errno.EACCES, "Permission denied"), False),
        (sqlite3.OperationalError("database or disk is full"), True),
        (sqlite3.DatabaseError("database disk image is malformed"), False),
        (ValueError("disk is full"), False),
    ],
)
def test_only_a_full_device_counts_as_out_of_space(exc: BaseException, full: bool) -> None:
    assert out_of_space(exc) is full


def test_any_command_writing_to_a_full_disk_is_one_line_naming_its_out(
    tmp_path: Path, monkeypatch
) -> None:
    """`docs --out`, `plot -o`, `bench --out`: a write that fails for lack of space names the
    file as given, exit 1, no traceback."""
    import workbench.study.store.files as files_mod

    def full(*args, **kwargs):
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(files_mod, "atomic_write_chunks", full)
    out = tmp_path / "reference.md"
    rc, _, err = run_cli(["docs", "--out", str(out)])
    line = _last_line(err)
    assert rc == 1 and len(err.strip().splitlines()) == 1, err
    assert line == f"error: --out={str(out)!r}: no space left on the device (No space left on " \
        "device); free some space"  # fmt: skip
    assert not out.exists()
