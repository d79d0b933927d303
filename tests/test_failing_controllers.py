"""A controller that fails, hangs, raises or cannot be built costs its own runs only: each
failure is a failed run with its reason and step, shown as failed (never as a number), and
the other cells of the compare are unchanged."""

from __future__ import annotations

import json
import time
from pathlib import Path

import pandas as pd
import pytest

import workbench.cli.compare as compare_mod
import workbench.study.tasks as tasks_mod
from tests.helpers import FAULTY
from tests.helpers import faulty_controllers as fc
from tests.helpers.cli import run_cli
from workbench.cli.main import main
from workbench.sim.metrics import run_metrics
from workbench.sim.registry import ControllerSpec, make_controller
from workbench.sim.runner import run
from workbench.sim.scenario import builtin_scenario
from workbench.study.executor import ProcessExecutor

SHORT = builtin_scenario("paper-case1").with_(duration=1.0, steady_start=0.5)


# --- fault injection ------------------------------------------------------------------------------

FAULTS = {
    "raise_at_step": "step raised RuntimeError: injected fault",
    "nan_at_step": "step returned a non-finite command",
    "wrong_shape": "step returned shape (2,), expected (3,)",
    "slow_step": "over the budget 200 ms",
    "broken_init": "ValueError: constructor exploded",
}


@pytest.fixture(scope="module")
def faulty(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("faulty") / "r"
    argv = ["compare", "--quick", "--seeds", "2", "--only", "table5", "--out", str(out)]
    argv += ["--jobs", "2", "--step-budget-ms", "200"]
    for cls in ("RaiseAtStep", "NaNAtStep", "WrongShape", "SlowStep", "BrokenInit"):
        argv += ["--controller", f"{FAULTY}:{cls}"]
    assert main(argv) == 1  # every run of these controllers failed: the report says why
    return out


def test_faulty_controllers_fail_with_reason_and_step(faulty: Path) -> None:
    fails = pd.read_csv(faulty / "tables" / "failures.csv")
    assert set(fails["controller"]) == set(FAULTS)
    assert len(fails) == len(FAULTS) * 3 * 2  # every case and seed of each
    for name, reason in FAULTS.items():
        mine = fails[fails["controller"] == name]
        assert mine["reason"].str.contains(reason, regex=False).all(), name
        assert (mine["status"] == "failed").all()
        expected_t = 0.0 if name == "broken_init" else fc.FAIL_STEP * 0.01
        assert mine["time_s"].tolist() == pytest.approx([expected_t] * 6), name


def test_failed_cells_are_shown_as_failed_never_as_numbers(faulty: Path) -> None:
    table = pd.read_csv(faulty / "tables" / "table5.csv")
    bad = table[table["controller"].isin(list(FAULTS))]
    assert len(bad) == len(FAULTS) * 9
    assert (bad["no_value"] == "failed").all()
    assert bad["whole_mean"].isna().all() and bad["steady_mean"].isna().all()
    assert (bad["status"] == "0/2 ok; 2 failed").all()
    html = (faulty / "index.html").read_text()
    assert f"{len(FAULTS) * 6} runs did not finish ok" in html


def test_healthy_cells_are_unchanged_by_faulty_neighbours(faulty: Path) -> None:
    """TDC, case 1, seed 1 in the faulty compare equals a direct run of the runner."""
    runs = pd.read_csv(faulty / "data" / "runs.csv")
    healthy = runs[runs["spec_name"].isin(["linear", "tdc", "enkf_tde"])]
    assert (healthy["status"] == "ok").all() and len(healthy) == 18
    sc = builtin_scenario("paper-case1")
    sc = sc.with_(duration=10.0, steady_start=5.0)  # what --quick does
    spec = ControllerSpec("tdc", {"estimator": "raw"})
    direct = run_metrics(run(sc, make_controller(spec), seed=1))
    row = healthy[(healthy["spec_key"] == spec.key()) & (healthy["seed"] == 1)]
    row = row[row["scenario_digest"] == sc.digest()]
    assert len(row) == 1
    for key in ("rms_whole_x", "rms_whole_y", "rms_steady_z", "max_err_y", "effort"):
        assert row[key].item() == pytest.approx(direct[key], rel=1e-12), key


def test_unavailable_mpc_is_reported_not_fatal(tmp_path, monkeypatch) -> None:
    reason = "controllers.mpc cannot be imported: ImportError: no solver <here>"
    monkeypatch.setattr(compare_mod, "_mpc_unavailable", lambda entries: reason)
    out = tmp_path / "r"
    rc, _, err = run_cli(
        ["compare", "--quick", "--seeds", "1", "--only", "table7", "--out", str(out)]
        + ["--jobs", "1"]
    )
    assert rc == 0, err
    table = pd.read_csv(out / "tables" / "table7.csv")
    mpc = table[table["controller"].str.startswith("MPC")]
    assert len(mpc) == 9 and (mpc["no_value"] == "unavailable").all()
    enkf = table[table["controller"].str.startswith("EnKF")]
    assert enkf["whole_mean"].notna().all()
    html = (out / "index.html").read_text()
    assert "no solver &lt;here&gt;" in html


# --- controllers ----------------------------------------------------------------------------------

FAILURES = {
    "ComplexStep": (fc.FAIL_STEP, "complex numbers"),
    "StringStep": (fc.FAIL_STEP, "not 3 real forces"),
    "EstimateRaises": (fc.FAIL_STEP, "estimate() raised LookupError: no estimate today"),
    "EstimateWrongShape": (fc.FAIL_STEP, "estimate() returned"),
    "TextTauLimit": (0, "tau_limit='300 N'"),
    "ExitInStep": (fc.FAIL_STEP, "step raised SystemExit"),
    "MaskedStep": (fc.FAIL_STEP, "masked array with masked entries"),
    "EstimateSingleArray": (0, "expected a pair (eta_hat, v_hat)"),
    "EstimateTriple": (0, "expected a pair (eta_hat, v_hat)"),
    "ZeroDecisionPeriod": (0, "decision_period=0: must be an integer >= 1"),
    "TextNeedsOracle": (0, "needs_oracle='no': must be True or False"),
}


@pytest.mark.parametrize("cls", sorted(FAILURES))
def test_whatever_a_controller_returns_or_raises_is_its_failure(cls: str) -> None:
    step, reason = FAILURES[cls]
    trace = run(SHORT, getattr(fc, cls)())
    assert trace.status == "failed" and trace.fail_step == step, trace.reason
    assert reason in trace.reason
    assert trace.n_done == step and trace.eta_hat.shape == (step, 3)
    run_metrics(trace)  # a failed trace is still summarised


def test_the_reason_names_the_controller_file_and_line_and_the_trace_keeps_the_traceback(
    tmp_path: Path,
) -> None:
    trace = run(SHORT, fc.RaiseAtStep())
    assert "(faulty_controllers.py, line " in trace.reason
    assert 'raise RuntimeError("injected fault")' in trace.traceback
    path = tmp_path / "t.npz"
    trace.save(path)
    assert type(trace).load(path).traceback == trace.traceback


def test_sys_exit_and_keyboard_interrupt_in_step_fail_the_run_not_the_tool(
    short_toml: Path,
) -> None:
    for cls in ("ExitInStep", "InterruptInStep"):
        argv = ["run", "--scenario", str(short_toml), "--controller", f"{FAULTY}:{cls}"]
        rc, out, err = run_cli(argv)
        assert rc == 1, (cls, out, err)
        assert "failed" in out and "raised" in out and "line" in out, out
    rc, out, err = run_cli(["--debug", *argv])
    assert rc == 1 and "Traceback" in err and "raise KeyboardInterrupt" in err


def test_a_step_that_never_returns_is_stopped_by_the_budget_and_the_deadline() -> None:
    start = time.monotonic()
    trace = run(SHORT, fc.HangStep(), step_budget_s=0.2)
    assert trace.status == "failed" and trace.fail_step == fc.FAIL_STEP
    assert "over the budget 200 ms (stopped)" in trace.reason
    trace = run(SHORT, fc.HangStep(), deadline_s=0.5)
    assert trace.status == "failed" and "deadline 0.5 s" in trace.reason
    assert time.monotonic() - start < 30


def _unstoppable(x: int) -> int:
    if x == 1:
        fc.UnstoppableStep().step(type("O", (), {"k": fc.FAIL_STEP})())
    return x * x


@pytest.mark.serial  # a 1-s deadline on a pool that must start inside it
def test_a_worker_stuck_past_the_deadline_is_killed_and_its_run_failed(monkeypatch) -> None:
    monkeypatch.setattr("workbench.study.executor.deadline_grace", lambda d: 0.5)
    ex = ProcessExecutor(2, deadline_s=1.0, on_timeout=lambda item: ("timed out", item))
    out = dict(ex.imap(_unstoppable, [0, 1, 2, 3, 4]))
    assert out == {0: 0, 1: ("timed out", 1), 2: 4, 3: 9, 4: 16}


@pytest.fixture(scope="module")
def extra_compare(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("extra") / "r"
    argv = ["compare", "--quick", "--seeds", "1", "--only", "table5", "--out", str(out)]
    argv += ["--jobs", "2", "--run-deadline-s", "3", "--controller", "enkf_tde"]
    argv += ["--controller", f"{FAULTY}:HangStep"]
    rc, _, err = run_cli(argv)
    assert rc == 1 and "every run of hang_step failed" in err, err
    return out


def test_an_extra_controller_equal_to_a_builtin_cell_adds_no_row(extra_compare: Path) -> None:
    table = pd.read_csv(extra_compare / "tables" / "table5.csv")
    per_case = table.groupby(["case", "axis"]).size()
    assert (per_case == 4).all(), table[["controller", "case", "axis"]]  # 3 built-ins + hang
    assert table["controller"].str.startswith("EnKF").sum() == 9


def test_a_hanging_controller_cannot_hang_a_compare(extra_compare: Path) -> None:
    fails = pd.read_csv(extra_compare / "tables" / "failures.csv")
    assert set(fails["controller"]) == {"hang_step"} and len(fails) == 3
    assert fails["reason"].str.contains("deadline 3 s").all()


@pytest.mark.parametrize(
    ("cls", "reason"),
    [
        ("InfoRaises", "info() raised RuntimeError: no counters"),
        ("InfoList", "info() returned list"),
    ],
)
def test_an_info_that_raises_or_is_not_a_dict_fails_its_run(cls: str, reason: str) -> None:
    trace = run(SHORT, getattr(fc, cls)())
    assert trace.status == "failed" and reason in trace.reason, trace.reason
    assert trace.fail_step == SHORT.n_steps  # every step ran: the trace is whole
    assert trace.info == {}


def test_run_json_reports_a_masked_command_and_a_single_array_estimate_as_failed(
    short_toml: Path,
) -> None:
    for cls in ("MaskedStep", "EstimateSingleArray"):
        argv = ["run", "--scenario", str(short_toml), "--controller", f"{FAULTY}:{cls}", "--json"]
        rc, out, err = run_cli(argv)
        assert rc == 1, (cls, err)
        assert json.loads(out)["status"] == "failed"


def test_a_run_that_breaks_after_construction_is_not_called_construction_failed(
    monkeypatch,
) -> None:
    def broken(*args, **kwargs):
        raise TypeError("runner bug")

    monkeypatch.setattr(tasks_mod, "run", broken)
    task = tasks_mod.RunTask("r", SHORT, ControllerSpec("tdc"), 0, False, ())
    row = tasks_mod.run_task(task)["row"]
    assert row["status"] == "failed"
    assert "construction" not in row["reason"] and "TypeError: runner bug" in row["reason"]
