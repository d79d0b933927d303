"""`report` on data that is damaged, incomplete or cannot be written: one line that names what
is wrong and gives advice that fits the directory (a study's report is rebuilt by its study,
never by `compare`), exit 2, nothing lost."""

from __future__ import annotations

import csv
import errno
import shutil
import sqlite3
from pathlib import Path

import pytest

import workbench.report.html as html_mod
from tests.helpers.cli import one_line, run_cli

HERE = Path(__file__).parent
OLD = HERE / "data" / "old_format"

STUDY = """
title = "tiny"
seeds = 1
[[scenario]]
label = "a"
base = "paper-case1"
duration = 1.0
steady_start = 0.5
[[controller]]
label = "TDC"
name = "tdc"
"""


@pytest.fixture(scope="module")
def study_report(tmp_path_factory) -> tuple[Path, Path]:
    """(the study file, its report directory)."""
    root = tmp_path_factory.mktemp("study")
    path = root / "tiny.toml"
    path.write_text(STUDY)
    out = root / "out"
    rc, _, err = run_cli(["study", str(path), "--no-timing", "--jobs", "1", "--out", str(out)])
    assert rc == 0, err
    return path, out


def _copy(out: Path, tmp_path: Path) -> Path:
    dest = tmp_path / "copy"
    shutil.copytree(out, dest)
    return dest


def _set_part(out: Path, part: str, body: str) -> None:
    db = sqlite3.connect(out / "data" / "results.sqlite")
    with db:
        db.execute("UPDATE documents SET body = ? WHERE part = ?", (body, part))
    db.close()


@pytest.mark.parametrize(("part", "kind"), [("settings", "dict"), ("provenance", "dict")])
def test_a_manifest_part_of_the_wrong_type_is_one_line_naming_it(
    study_report, tmp_path: Path, part: str, kind: str
) -> None:
    out = _copy(study_report[1], tmp_path)
    _set_part(out, part, "[1, 2]")
    rc, _, err = run_cli(["report", "--out", str(out)])
    line = one_line(err)
    assert rc == 2 and f"the manifest's {part} is a list, not a {kind}" in line


def test_damage_in_a_study_directory_advises_rerunning_the_study_not_compare(
    study_report, tmp_path: Path
) -> None:
    path, original = study_report
    out = _copy(original, tmp_path)
    _set_part(out, "settings", '"x"')
    rc, _, err = run_cli(["report", "--out", str(out)])
    line = one_line(err)
    assert rc == 2 and f"study {path}" in line and "compare" not in line


def test_a_report_that_cannot_be_written_is_not_called_damaged(
    study_report, tmp_path: Path, monkeypatch
) -> None:
    out = _copy(study_report[1], tmp_path)

    def full(*args, **kwargs):
        raise OSError(errno.ENOSPC, "No space left on device", str(out / "index.html"))

    monkeypatch.setattr(html_mod, "render_report", full)
    rc, _, err = run_cli(["report", "--out", str(out)])
    line = one_line(err)
    assert rc == 2 and "No space left on device" in line and "index.html" in line
    assert "damaged" not in line


def test_an_old_layout_without_its_runs_table_names_the_missing_file(tmp_path: Path) -> None:
    out = tmp_path / "old"
    shutil.copytree(OLD, out)
    (out / "data" / "runs.csv").unlink()
    rc, _, err = run_cli(["report", "--out", str(out)])
    line = one_line(err)
    assert rc == 2 and "runs.csv: missing" in line and "manifest counts 2" in line
    assert (out / "data" / "manifest.json").exists()  # nothing converted, nothing removed


def test_resume_over_text_where_a_number_belongs_is_one_line_advising_the_study(
    tmp_path: Path,
) -> None:
    """An old-layout cache row and runs.csv holding 'abc' as an RMS: refused before any run,
    the file untouched, and the advice reruns the study (not compare)."""
    out = tmp_path / "old"
    shutil.copytree(OLD, out)
    manifest = out / "data" / "manifest.json"
    manifest.write_text(manifest.read_text().replace("/tmp/oldfmt", str(out)))
    runs = out / "data" / "runs.csv"
    rows = list(csv.DictReader(runs.open()))
    rows[0]["rms_whole_x"] = "abc"
    with runs.open("w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)
    before = runs.read_text()
    argv = ["study", str(out / "study.toml"), "--out", str(out), "--resume", "--no-timing"]
    rc, _, err = run_cli(argv)
    line = one_line(err)
    assert rc == 2 and "rms_whole_x = 'abc'" in line and "runs.csv" in line
    assert f"study {out / 'study.toml'}" in line and "compare" not in line
    assert runs.read_text() == before


def _trace_ids(out: Path) -> list[str]:
    db = sqlite3.connect(out / "data" / "results.sqlite")
    ids = [r[0] for r in db.execute("SELECT run_id FROM traces ORDER BY run_id")]
    db.close()
    return ids


def _change_traces(out: Path, sql: str) -> None:
    db = sqlite3.connect(out / "data" / "results.sqlite")
    db.execute("PRAGMA foreign_keys = ON")
    with db:
        db.execute(sql)
    db.close()


def test_a_truncated_trace_is_one_line_naming_its_run_and_advising_the_study(
    study_report, tmp_path: Path
) -> None:
    path, original = study_report
    out = _copy(original, tmp_path)
    _change_traces(out, "UPDATE traces SET t = substr(t, 1, 10)")
    rc, _, err = run_cli(["report", "--out", str(out)])
    line = one_line(err)
    assert rc == 2 and "damaged trace of run" in line and "truncated" in line
    assert f"study {path}" in line and "compare" not in line


def test_a_missing_trace_a_figure_draws_is_named_and_resume_runs_it_again(
    study_report, tmp_path: Path
) -> None:
    path, original = study_report
    out = _copy(original, tmp_path)
    _change_traces(out, "DELETE FROM traces")
    rc, _, err = run_cli(["report", "--out", str(out)])
    line = one_line(err)
    assert rc == 2 and "traces the figures draw are missing" in line
    assert f"study {path}" in line and "--resume" in line
    rc, _, err = run_cli(["study", str(path), "--no-timing", "--jobs", "1", "--out", str(out),
                          "--resume"])  # fmt: skip
    assert rc == 0, err
    assert _trace_ids(out) == _trace_ids(original)
    rc, _, err = run_cli(["report", "--out", str(out)])
    assert rc == 0, err


def test_a_run_that_failed_before_its_first_step_needs_no_trace(tmp_path: Path) -> None:
    faulty = HERE / "helpers" / "faulty_controllers.py"
    path = tmp_path / "broken.toml"
    path.write_text(STUDY.replace('name = "tdc"', f'name = "{faulty}:BrokenInit"'))
    out = tmp_path / "out"
    rc, _, err = run_cli(["study", str(path), "--no-timing", "--jobs", "1", "--out", str(out)])
    assert rc == 1, err
    rc, _, err = run_cli(["report", "--out", str(out)])
    assert rc == 0, err
