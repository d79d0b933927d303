"""A study's report and output speak of the study: its progress lines, its compute-time text,
its 1-seed tables (a note, no empty intervals) and a controller file that does not import
(named by its [[controller]] index and label)."""

from __future__ import annotations

from pathlib import Path

import pytest

from workbench.cli.main import main
from workbench.study.studyfile import StudyError, load_study_file

STUDY = """
title = "one seed"
seeds = 1
baseline = "TDC"
[[scenario]]
label = "short"
base = "paper-case1"
duration = 1.0
steady_start = 0.5
[[controller]]
label = "TDC"
name = "tdc"
[[controller]]
label = "PD"
name = "linear"
"""


@pytest.fixture(scope="module")
def one_seed(tmp_path_factory):
    root = tmp_path_factory.mktemp("one_seed")
    path = root / "s.toml"
    path.write_text(STUDY)
    return root / "out", path


def test_a_one_seed_study_says_so_instead_of_empty_intervals(one_seed, capsys) -> None:
    out, path = one_seed
    assert main(["study", str(path), "--jobs", "1", "--out", str(out)]) == 0
    err = capsys.readouterr().err
    assert "compare:" not in err  # progress lines (stderr is no terminal here) say study:
    assert any(line.startswith("study:") for line in err.splitlines()), err
    html = (out / "index.html").read_text()
    assert "[95% CI]" not in html
    assert "One seed per cell: no 95% interval" in html
    assert "this compare" not in html and "the compare ran" not in html
    assert "do not list step_time" in html


def test_a_controller_file_that_fails_to_import_is_named(tmp_path: Path) -> None:
    (tmp_path / "bad.py").write_text("def broken(:\n")
    text = STUDY + '[[controller]]\nlabel = "Mine"\nname = "bad.py:Law"\n'
    path = tmp_path / "s.toml"
    path.write_text(text)
    with pytest.raises(StudyError, match=r"\[\[controller\]\] 3 \('Mine'\) name: .*import failed"):
        load_study_file(path)
