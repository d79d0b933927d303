"""The search examples in examples/studies/ (files with a [search] table) read, and run in
quick mode to a report with the search's section."""

from __future__ import annotations

import tomllib
from pathlib import Path

import pandas as pd

from workbench.cli.main import main
from workbench.study.search.api import load_search

ROOT = Path(__file__).resolve().parents[1]
SEARCHES = sorted(
    p
    for p in (ROOT / "examples" / "studies").glob("*.toml")
    if "search" in tomllib.loads(p.read_text())
)


def test_the_search_examples_exist_and_read():
    names = {p.stem for p in SEARCHES}
    assert {"tune_paper_case", "stress_tdc"} <= names
    tune = load_search(ROOT / "examples" / "studies" / "tune_paper_case.toml")
    labels = [c.label for c in tune.study.controllers]
    assert labels == ["TDC", "EnKF-TDE (N=100)", "Linear (PD)"]
    assert set(tune.search.spaces) == set(labels)  # every controller searched, one budget
    assert len({tuple(s.names) for s in tune.search.spaces.values()}) == 1
    assert set(tune.search.heldout_seeds).isdisjoint(tune.search.seeds)


def test_the_stress_example_runs_quick_to_a_report(tmp_path):
    path = ROOT / "examples" / "studies" / "stress_tdc.toml"
    out = tmp_path / "report"
    assert main(["study", str(path), "--quick", "--jobs", "2", "--out", str(out)]) == 0
    html = (out / "index.html").read_text()
    assert "Worst case" in html and "worst_case.toml" in html
    runs = pd.read_csv(out / "data" / "runs.csv")
    # the worst case ran again for its trace: the same run (id), so the trial's own row
    assert set(runs["phase"]) == {"trial"} and set(runs["search"]) == {"stress"}
    assert (out / "data" / "worst_case.toml").is_file()


def test_the_tune_example_runs_quick_to_a_report(tmp_path):
    path = ROOT / "examples" / "studies" / "tune_paper_case.toml"
    out = tmp_path / "report"
    assert main(["study", str(path), "--quick", "--jobs", "2", "--out", str(out)]) == 0
    html = (out / "index.html").read_text()
    assert "Best points and their confirmation" in html
    assert "Tuned controllers, held-out" in html
