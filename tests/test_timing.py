"""The serial timing pass: compute times measured in one quiet process, not in the workers."""

from __future__ import annotations

from pathlib import Path

import pandas as pd
import pytest

import workbench.cli.compare as compare_cli
from tests import helpers
from tests.helpers.sleep_controller import PERIOD, SLEEP_S
from workbench.cli.main import main
from workbench.sim.registry import ControllerSpec, controller_entries
from workbench.sim.scenario import builtin_scenario
from workbench.study.base import Study
from workbench.study.experiments import Cell, Experiment
from workbench.study.results import ResultStore
from workbench.study.timing import TimedCell, time_cell

# a known sleep measured to within 10 %: wall-clock bounds want the machine to themselves
pytestmark = pytest.mark.serial

SLEEPER = f"{helpers.SLEEPER}:SleepAtDecisions"
FAULTY = helpers.FAULTY

TIMING = ("step_us", "run_compute_s", "wall_s", "solver_time")  # the workers' own clocks


def tiny_experiments(plan) -> list[Experiment]:
    """A 2-s scenario: an RMS table and a step-time table of TDC and the sleeping controller."""
    sc = plan.scenario("paper-case1").with_(duration=2.0, steady_start=1.0)
    specs = [plan.spec("tdc", "TDC", estimator="raw"), *plan.extra]
    cells = tuple(Cell({"controller": s.display}, sc, s, plan.seeds) for s in specs)
    return [
        Experiment("accuracy", "RMS", "test", "rms", cells),
        Experiment("timed", "Per-step time", "test", "step_time", cells),
    ]


def tiny_studies(plan) -> list[Study]:
    return [Study("paper", "tiny", "paper", tuple(tiny_experiments(plan)))]


def compare(out: Path, *extra: str) -> Path:
    argv = ["compare", "--seeds", "2", "--out", str(out), "--controller", SLEEPER]
    assert main([*argv, "--timing-reps", "2", *extra]) == 0
    return out


@pytest.fixture(scope="module")
def reports(tmp_path_factory) -> dict[str, Path]:
    root = tmp_path_factory.mktemp("timing")
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(compare_cli, "compare_studies", tiny_studies)
        return {
            "jobs1": compare(root / "jobs1", "--jobs", "1"),
            "jobs2": compare(root / "jobs2", "--jobs", "2"),
            "untimed": compare(root / "untimed", "--jobs", "2", "--no-timing"),
        }


def timing_row(out: Path, label: str) -> dict:
    doc = ResultStore(out).read_timing()
    return next(r for r in doc["rows"] if r["label"] == label)


@pytest.mark.parametrize("which", ["jobs1", "jobs2"])
def test_a_known_sleep_is_measured_within_10_percent(reports, which) -> None:
    row = timing_row(reports[which], "sleep_at_decisions")
    assert row["status"] == "ok" and row["reps"] == 2
    assert row["decision_period"] == PERIOD and row["decision_steps"] == 200 // PERIOD
    # sleep is a lower bound on wall time; the median is robust to a few slow wake-ups
    assert 0.95 * SLEEP_S * 1e6 <= row["wall_median_us"] <= 1.10 * SLEEP_S * 1e6
    assert row["cpu_median_us"] < 0.1 * SLEEP_S * 1e6  # a sleeping thread uses no CPU
    assert row["replay_same_run"] is True  # the replay is the recorded run, bit for bit
    table = pd.read_csv(reports[which] / "tables" / "timed.csv")
    shown = table[table["controller"] == "sleep_at_decisions"]
    assert shown["wall_median_us"].item() == row["wall_median_us"]


def test_accuracy_columns_identical_with_and_without_the_timing_pass(reports) -> None:
    def accuracy(out: Path) -> pd.DataFrame:
        frame = pd.read_csv(out / "data" / "runs.csv")
        keep = [c for c in frame.columns if not any(t in c for t in TIMING)]
        return frame[sorted(keep)]

    base = accuracy(reports["jobs1"])
    assert len(base) == 4 and set(base["status"]) == {"ok"}
    for other in ("jobs2", "untimed"):
        pd.testing.assert_frame_equal(base, accuracy(reports[other]))
        a = (reports["jobs1"] / "tables" / "accuracy.csv").read_bytes()
        assert a == (reports[other] / "tables" / "accuracy.csv").read_bytes()


def test_without_the_pass_no_compute_time_is_shown(reports) -> None:
    out = reports["untimed"]
    assert ResultStore(out).read_timing() is None
    table = pd.read_csv(out / "tables" / "timed.csv")
    assert table["wall_mean_us"].isna().all()
    assert (table["timing"] == "not timed (--no-timing)").all()
    md = (out / "tables" / "timed.md").read_text()
    assert "not timed (--no-timing)" in md


def test_displayed_tables_never_carry_the_workers_times(reports) -> None:
    for out in reports.values():
        for csv in (out / "tables").glob("*.csv"):
            assert not any("step_us" in c for c in pd.read_csv(csv).columns), csv.name
    html = (reports["jobs2"] / "index.html").read_text()
    assert "serial timing pass" in html and "Machine shared" in html


def test_resume_reuses_the_timing_only_for_the_same_repetitions(reports) -> None:
    out = reports["jobs1"]
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(compare_cli, "compare_studies", tiny_studies)
        before = timing_row(out, "TDC")
        compare(out, "--jobs", "1", "--resume")
        doc = ResultStore(out).read_timing()
        assert doc["meta"]["reused"] is True and timing_row(out, "TDC") == before
        argv = ["compare", "--seeds", "2", "--out", str(out), "--controller", SLEEPER]
        assert main([*argv, "--jobs", "1", "--resume", "--timing-reps", "1"]) == 0
        doc = ResultStore(out).read_timing()
        assert doc["meta"]["reused"] is False and doc["meta"]["reps"] == 1


@pytest.mark.parametrize(
    ("cls", "name", "fragment"),
    [("RaiseAtStep", "raise_at_step", "injected fault"), ("BrokenInit", "broken_init", "exploded")],
)
def test_a_misbehaving_controller_is_a_failed_timing_row(cls, name, fragment) -> None:
    entries = controller_entries([f"{FAULTY}:{cls}"])
    sc = builtin_scenario("paper-case1").with_(duration=1.0, steady_start=0.5)
    row = time_cell(TimedCell(sc, ControllerSpec(name), 0, "rid"), entries, reps=2)
    assert row["status"] == "failed" and fragment in row["reason"]
    assert "wall_mean_us" not in row


def test_timing_rejects_bad_repetitions(capsys) -> None:
    assert main(["compare", "--only", "table4", "--timing-reps", "0"]) == 2
    assert "--timing-reps=0" in capsys.readouterr().err


def test_the_step_time_table_shows_the_hold_steps_beside_the_decisions(reports) -> None:
    """A controller deciding every PERIOD steps holds in between: the table shows the hold
    steps' mean and their share of the time per simulated second, from the timing pass."""
    out = reports["jobs1"]
    row = timing_row(out, "sleep_at_decisions")
    table = pd.read_csv(out / "tables" / "timed.csv")
    shown = table[table["controller"] == "sleep_at_decisions"]
    assert shown["hold_mean_us"].item() == row["hold_mean_us"] > 0
    assert shown["hold_per_sim_s_ms"].item() == row["hold_per_sim_s_ms"] > 0
    assert shown["hold_per_sim_s_ms"].item() < shown["per_sim_s_ms"].item()  # decisions cost more
    md = (out / "tables" / "timed.md").read_text()
    assert "hold step mean (us)" in md and "of which holds (ms)" in md
