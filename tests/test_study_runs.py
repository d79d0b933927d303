"""A study's runs: the paired comparison from the rows, one worker or two, resume, and failed
runs counted, never averaged."""

from __future__ import annotations

import math

import pandas as pd
import pytest

from tests.helpers import ROOT
from tests.helpers.study_files import SMALL, write
from workbench.cli.main import main
from workbench.report.tables import t_interval
from workbench.study.api import run_study

AXES = ("x", "y", "z")
ACCURACY = [f"rms_{k}_{a}" for k in ("whole", "steady") for a in AXES] + ["effort", "status"]


def test_paired_comparison_matches_per_seed_rows(tmp_path):
    out = tmp_path / "out"
    path = write(tmp_path, SMALL)
    assert main(["study", str(path), "--jobs", "1", "--out", str(out)]) == 0
    paired = pd.read_csv(out / "tables" / "study_paired.csv")
    runs = pd.read_csv(out / "data" / "runs.csv")
    row = paired[paired["metric"] == "rms_whole_x"].iloc[0]
    a = runs[runs["spec_key"] == row["spec_key"]].set_index("seed")["rms_whole_x"]
    b = runs[runs["spec_key"] == row["baseline_spec_key"]].set_index("seed")["rms_whole_x"]
    assert list(a.index) == list(b.index) == [0, 1, 2]
    # an RMS is positive: the geometric mean of the per-seed ratios, a t-interval on the logs
    logs = [math.log(a[s] / b[s]) for s in range(3)]
    m, lo, hi = t_interval(logs)
    assert row["ratio_mean"] == pytest.approx(math.exp(m), rel=1e-12)
    assert (row["ratio_lo"], row["ratio_hi"]) == pytest.approx((math.exp(lo), math.exp(hi)))
    assert math.isnan(row["diff_mean"])  # one statistic per quantity: no linear difference
    assert row["n_better"] == sum(v < 0 for v in logs)
    assert row["pairs"] == 3
    assert row["controller"] == "EnKF" and row["baseline"] == "TDC"


def test_one_and_two_workers_give_identical_numbers(tmp_path):
    text = (
        SMALL.replace("seeds = 3", "seeds = 2")
        + """
[[controller]]
label = "KF-TDE"
name = "kf_tde"
[[sweep]]
field = "drag_scale"
values = [0.5, 2.0]
"""
    )
    path = write(tmp_path, text)
    one = run_study(path, jobs=1)
    two = run_study(path, jobs=2, out=tmp_path / "two")
    assert len(one) == 2 * 3 * 2  # drag x controllers x seeds
    assert set(one["controller"]) == {"TDC", "KF-TDE", "EnKF"}
    assert list(one["drag_scale"].unique()) == [0.5, 2.0]
    pd.testing.assert_frame_equal(one[ACCURACY], two[ACCURACY])
    assert (tmp_path / "two" / "data" / "runs.csv").is_file()


def test_resume_reuses_every_run_and_bench_times_a_study(tmp_path, capsys):
    from workbench.cli.bench import bench_study

    path = write(tmp_path, SMALL.replace("seeds = 3", "seeds = 2"))
    out = tmp_path / "out"
    assert main(["study", str(path), "--jobs", "1", "--out", str(out)]) == 0
    first = pd.read_csv(out / "data" / "runs.csv")
    capsys.readouterr()
    assert main(["study", str(path), "--jobs", "1", "--out", str(out), "--resume"]) == 0
    # 2 controllers x 2 seeds, and the hidden zero-force reference's 2 runs
    assert "(6 reused," in capsys.readouterr().out
    pd.testing.assert_frame_equal(first, pd.read_csv(out / "data" / "runs.csv"))
    assert (first["controller"] == "zero_force").sum() == 2
    timed = bench_study(str(path), quick=True)
    assert timed["runs"] == 6 and timed["cells"] == 2 and timed["wall_s"] > 0


def test_failed_runs_are_counted_not_averaged(tmp_path):
    faulty = ROOT / "tests" / "helpers" / "faulty_controllers.py"
    text = (
        SMALL.replace("seeds = 3", "seeds = 2")
        + f"""
[[controller]]
label = "raises"
name = "{faulty}:RaiseAtStep"
"""
    )
    out = tmp_path / "out"
    # every run of "raises" failed: exit 1, and the report still says why
    assert main(["study", str(write(tmp_path, text)), "--jobs", "1", "--out", str(out)]) == 1
    table = pd.read_csv(out / "tables" / "study_summary.csv")
    row = table[table["controller"] == "raises"].iloc[0]
    assert row["ok"] == 0 and row["status"].startswith("0/2 ok; 2 failed")
    assert math.isnan(row["rms_whole_x_mean"])
    paired = pd.read_csv(out / "tables" / "study_paired.csv")
    assert (paired[paired["controller"] == "raises"]["pairs"] == 0).all()
    assert "2 runs did not finish ok" in (out / "index.html").read_text()
