"""Metrics a researcher chooses: each built-in equals a hand computation on a synthetic step
response; a metric from a file runs in a study, is added to a finished study without running
a simulation again (no new rows, the same run ids), and one that raises gives its reason in the
report while every other value stays; one interval function for study and compare."""

from __future__ import annotations

import math
import sqlite3
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from scipy import stats

from workbench.cli.main import main
from workbench.report import intervals, study_tables
from workbench.report.tables import Results
from workbench.sim import metric_defs
from workbench.sim.metrics import run_metrics
from workbench.sim.trace import Trace
from workbench.study import metric_registry
from workbench.study.studyfile import StudyError, load_study_file


def step_trace() -> Trace:
    """A 1 m step on x at T = 0.5 s: e_x = 0, 0.5, -0.2, 0.04, -0.005, 0, 0 (overshoot 0.2)."""
    t = np.arange(7) * 0.5
    eta_r = np.zeros((7, 3))
    eta_r[1:, 0] = 1.0
    eta = np.zeros((7, 3))
    eta[:, 0] = [0.0, 0.5, 1.2, 0.96, 1.005, 1.0, 1.0]
    nu = np.zeros((7, 3))
    nu[:, 0] = [0.0, 1.0, 0.5, -0.2, 0.1, 0.0, 0.0]
    tau = np.zeros((6, 3))
    tau[:, 0] = [10.0, 5.0, -2.0, 1.0, 0.0, 0.0]
    tau[:, 1] = [1.0, 1.0, 1.0, 1.0, 1.0, 1.0]  # constant: no chattering, some energy_sq
    nan = np.full((6, 3), np.nan)
    return Trace(t, eta, nu, eta_r, np.zeros((7, 3)), tau, nan, np.zeros(0, np.int64), nan, nan,
                 T=0.5, steady_start=1.0)  # fmt: skip


def test_each_builtin_equals_a_hand_computation() -> None:
    tr = step_trace()
    # left rectangles of width 0.5 over k = 0..5 (the last instant ends the run)
    assert metric_defs.iae(tr) == pytest.approx([0.5 * (0.5 + 0.2 + 0.04 + 0.005), 0, 0])
    assert metric_defs.ise(tr) == pytest.approx([0.5 * (0.25 + 0.04 + 0.0016 + 0.000025), 0, 0])
    assert metric_defs.itae(tr) == pytest.approx(
        [0.5 * (0.5 * 0.5 + 1.0 * 0.2 + 1.5 * 0.04 + 2 * 0.005), 0, 0]
    )
    # 2 %: |e| > 0.02 last at t = 1.5, so within the band from t = 2.0; 5 %: from t = 1.5
    assert metric_defs.settling_time(tr)[0] == 2.0
    assert metric_defs.settling_time(tr, 0.05)[0] == 1.5
    assert metric_defs.settling_time(tr, 0.01)[0] == 2.0
    assert list(metric_defs.settling_time(tr)[1:]) == [0.0, 0.0]  # y, z never leave the band
    over = metric_defs.overshoot(tr)
    assert over[0] == pytest.approx(0.2) and math.isnan(over[1]) and math.isnan(over[2])
    assert metric_defs.energy_abs(tr) == pytest.approx(0.5 * (5.0 + 1.0 + 0.2))
    assert metric_defs.energy_sq(tr) == pytest.approx(0.5 * (100 + 25 + 4 + 1) + 0.5 * 6)
    assert metric_defs.chattering(tr) == pytest.approx(5 + 7 + 3 + 1)
    row = run_metrics(tr)
    assert row["settling_time_x"] == 2.0 and row["settling_time_5pct_x"] == 1.5
    assert row["iae_x"] == pytest.approx(0.3725) and row["chattering"] == pytest.approx(16)
    for name, m in metric_registry.BUILTINS.items():  # every built-in's columns are in a run row
        if m.source == "row":
            assert set(m.columns()) <= set(row), name


def test_a_run_that_never_settles_has_no_settling_time() -> None:
    tr = step_trace()
    tr.eta[-1, 0] = 0.5  # ends outside every band
    assert math.isnan(metric_defs.settling_time(tr)[0])


def test_the_3d_rms_is_the_rms_of_the_euclidean_error() -> None:
    tr = step_trace()
    row = pd.DataFrame([run_metrics(tr)])
    err = tr.eta_r - tr.eta
    want = math.sqrt(np.mean(np.sum(err**2, axis=1)))
    assert metric_registry.derived_values(metric_registry.BUILTINS["rms_whole_3d"], row)[
        0
    ] == pytest.approx(want)


# --- intervals -------------------------------------------------------------------------------


def test_paired_log_ratio_is_the_paired_t_test_on_logs() -> None:
    rng = np.random.default_rng(3)
    b = rng.uniform(0.5, 2.0, 12)
    a = b * rng.uniform(0.7, 1.1, 12)
    r = intervals.paired_log_ratio(a, b)
    test = stats.ttest_rel(np.log(a), np.log(b))
    assert r.p_value == pytest.approx(test.pvalue, rel=1e-12)
    assert r.estimate == pytest.approx(math.exp(np.mean(np.log(a / b))))
    lo, hi = stats.t.interval(0.95, 11, np.mean(np.log(a / b)), stats.sem(np.log(a / b)))
    assert (r.lo, r.hi) == pytest.approx((math.exp(lo), math.exp(hi)))
    assert r.n == 12 and r.n_better == int(np.sum(a < b))
    same = intervals.paired_log_ratio(b, b)
    assert same.estimate == 1.0 and same.p_value == 1.0 and same.n_better == 0
    d = intervals.paired_difference(a, b)
    assert d.p_value == pytest.approx(stats.ttest_rel(a, b).pvalue, rel=1e-12)


def test_positive_intervals_never_go_below_zero() -> None:
    values = [0.01, 0.9, 0.02]  # the linear t-interval of these goes far below zero
    assert intervals.linear_t_interval(values)[1] < 0
    mean, lo, hi = intervals.mean_interval(values, positive=True)
    assert 0 < lo < mean < hi
    r = intervals.paired_log_ratio([0.01, 0.9, 0.02], [0.5, 0.01, 0.3])
    assert 0 < r.lo < r.estimate < r.hi


# --- a researcher's metric in a study --------------------------------------------------------

METRIC_FILE = '''
import numpy as np
from workbench import metric

@metric(unit="m", lower_is_better=True)
def final_error(trace):
    """|e| at the last stored instant, per axis"""
    return np.abs(trace.eta_r[-1] - trace.eta[-1]) + 1e-9

@metric(name="path_length", unit="m")
def length(trace):
    return float(np.sum(np.linalg.norm(np.diff(trace.eta, axis=0), axis=1)))

@metric(unit="m")
def broken(trace):
    raise ValueError("no luck with seed %d" % trace.seed)

def undeclared(trace):
    return 1.0
'''

STUDY = """
title = "user metrics"
seeds = 3
baseline = "TDC"
metrics = {metrics}
[[scenario]]
label = "short"
base = "paper-case1"
duration = 2.0
steady_start = 1.0
[[controller]]
label = "TDC"
name = "tdc"
[[controller]]
label = "PD"
name = "linear"
"""


def write_study(root: Path, metrics: list[str]) -> Path:
    (root / "my_metrics.py").write_text(METRIC_FILE)
    path = root / "s.toml"
    path.write_text(STUDY.format(metrics="[" + ", ".join(f'"{m}"' for m in metrics) + "]"))
    return path


def run_ids(out: Path) -> list[str]:
    with sqlite3.connect(out / "data" / "results.sqlite") as db:
        return sorted(r[0] for r in db.execute("SELECT run_id FROM runs"))


@pytest.fixture(scope="module")
def finished(tmp_path_factory):
    """A study run with built-in metrics only, then the same study with a researcher's
    metrics added and --resume: (output dir, run ids before, run ids after, stdout after)."""
    root = tmp_path_factory.mktemp("user_metrics")
    out = root / "out"
    path = write_study(root, ["rms_steady", "iae", "rms_steady_3d"])
    assert main(["study", str(path), "--jobs", "1", "--out", str(out), "--no-timing"]) == 0
    before = run_ids(out)
    write_study(root, ["rms_steady", "iae", "my_metrics.py:final_error",
                       "my_metrics.py:length", "my_metrics.py:broken", "overshoot"])  # fmt: skip
    args = ["study", str(path), "--jobs", "1", "--out", str(out), "--no-timing", "--resume"]
    assert main(args) == 0
    return out, before, run_ids(out)


def test_adding_a_metric_reruns_nothing(finished, capsys) -> None:
    out, before, after = finished
    # no new rows, the same run ids: 6 of the study and 3 of the hidden zero-force reference
    assert before == after and len(after) == 6 + 3


def test_a_metric_from_a_file_is_computed_from_the_stored_traces(finished) -> None:
    out, _, _ = finished
    res = Results.load(out)
    study = res.manifest["studies"][0]
    table = study_tables.summary_table(res, study)
    data = study_tables.study_data(res, study)
    final = next(m for m in data.metrics if m.name == "final_error")
    assert final.per_axis and final.columns() == ["user_final_error_x", "user_final_error_y",
                                                  "user_final_error_z"]  # fmt: skip
    length = next(m for m in data.metrics if m.name == "path_length")
    assert not length.per_axis
    runs = data.runs
    for i in range(len(study_tables.study_cells(res, study))):
        mine = runs[runs["cell"] == i]
        want = []
        for rid in mine["run_id"]:
            tr = res.store.load_trace(rid)  # every run of a study keeps its trace
            want.append(abs(tr["eta_r"][-1][0] - tr["eta"][-1][0]) + 1e-9)
        mean, lo, hi = intervals.mean_interval(want, positive=True)
        assert table.loc[i, "user_final_error_x_mean"] == pytest.approx(mean, rel=1e-12)
        assert table.loc[i, "user_final_error_x_lo"] == pytest.approx(lo, rel=1e-12)
        assert table.loc[i, "user_path_length_reason"] == ""


def test_a_raising_metric_gives_its_reason_and_loses_nothing_else(finished) -> None:
    out, _, _ = finished
    res = Results.load(out)
    study = res.manifest["studies"][0]
    table = study_tables.summary_table(res, study)
    assert all("broken raised ValueError: no luck with seed" in w
               for w in table["user_broken_reason"])  # fmt: skip
    assert table["user_broken_mean"].isna().all()
    assert table["rms_steady_x_mean"].notna().all() and table["iae_x_mean"].notna().all()
    html = (out / "index.html").read_text()
    assert "broken raised ValueError: no luck with seed" in html
    assert "user_final_error_x (m)" in html


def test_study_and_compare_take_the_same_interval_function(finished, monkeypatch) -> None:
    out, _, _ = finished
    calls = []  # `positive` of each call of the interval function, one cell or many at once
    one, many = intervals.mean_interval, intervals.mean_intervals

    def spy_one(values, positive=True, level=0.95):
        calls.append(positive)
        return one(values, positive, level)

    def spy_many(groups, positive=True, level=0.95):
        calls.append(positive)
        return many(groups, positive, level)

    monkeypatch.setattr(intervals, "mean_interval", spy_one)
    monkeypatch.setattr(intervals, "mean_intervals", spy_many)
    res = Results.load(out)
    study = res.manifest["studies"][0]
    table = study_tables.summary_table(res, study)
    assert calls and all(table["rms_steady_x_lo"] > 0)
    from workbench.report.tables import rms_table

    exp = res.experiment(study["experiments"][0])
    calls.clear()
    rms_table(res, exp)  # the compare's RMS table
    assert calls and all(calls)


def test_bad_metric_entries_are_one_line_errors(tmp_path) -> None:
    cases = {
        "nope": "unknown metric; allowed: rms_whole",
        "my_metrics.py:missing": "no function 'missing'",
        "gone.py:f": "not found",
        "my_metrics.py:undeclared": "declares no unit",
    }
    for spec, text in cases.items():
        path = write_study(tmp_path, ["rms_steady", spec])
        with pytest.raises(StudyError, match=text) as err:
            load_study_file(path)
        assert "\n" not in str(err.value) and spec in str(err.value)
    path = write_study(tmp_path, ["iae", "iae"])
    with pytest.raises(StudyError, match="listed twice"):
        load_study_file(path)


def test_an_installed_metric_is_found_by_its_entry_point(tmp_path, monkeypatch) -> None:
    site = tmp_path / "site"
    (site / "auv_metric_pkg").mkdir(parents=True)
    (site / "auv_metric_pkg" / "__init__.py").write_text(
        "from workbench import metric\n\n"
        "@metric(unit='N', lower_is_better=False, positive=False, per_axis=False)\n"
        "def peak(trace):\n    return float(abs(trace.tau).max())\n"
    )
    info = site / "auv_metric_pkg-0.1.dist-info"
    info.mkdir()
    (info / "METADATA").write_text("Metadata-Version: 2.1\nName: auv-metric-pkg\nVersion: 0.1\n")
    (info / "entry_points.txt").write_text("[auv_workbench.metrics]\npeak = auv_metric_pkg:peak\n")
    monkeypatch.syspath_prepend(str(site))
    m = metric_registry.load_metric("peak")
    assert (m.name, m.unit, m.lower_is_better, m.positive, m.per_axis) == (
        "peak",
        "N",
        False,
        False,
        False,
    )
    assert m.origin == "entry point peak" and m.columns() == ["user_peak"]
    assert m.function(step_trace()) == 10.0
    monkeypatch.delitem(sys.modules, "auv_metric_pkg", raising=False)


def test_a_stored_trace_keeps_the_velocity(finished) -> None:
    out, _, _ = finished
    res = Results.load(out)
    rid = res.runs["run_id"].iloc[0]
    stored = res.store.load_trace(rid)
    assert stored["nu"].shape == stored["eta"].shape and np.isfinite(stored["nu"]).all()
    assert np.abs(stored["nu"]).max() > 0


def test_a_metric_file_gone_since_the_run_gives_a_reason_on_re_render(finished, capsys) -> None:
    out, _, _ = finished
    res = Results.load(out)
    spec = res.manifest["studies"][0]["meta"]["metric_specs"]["final_error"]
    file = Path(spec.rpartition(":")[0])
    moved = file.with_suffix(".away")
    file.rename(moved)
    try:
        assert main(["report", "--out", str(out)]) == 0
        html = (out / "index.html").read_text()
        assert "file not found" in html  # the cells of that metric say why
        table = pd.read_csv(out / "tables" / "study_summary.csv")
        assert table["rms_steady_x_mean"].notna().all()  # nothing else is lost
    finally:
        moved.rename(file)
    capsys.readouterr()
