"""No command hangs on a controller that hangs: `check-controller` and `run` end within their
deadline, naming where the controller hung (construction, reset or step k), whether its own
timer (SIGALRM) stops it or, where no signal reaches it, its process is killed; a controller
that ends its own process is a failed check or run, not the end of the tool."""

from __future__ import annotations

import contextlib
import io
import json
import time
from pathlib import Path

import numpy as np
import pytest

from tests.helpers import fatal_controllers as fatal
from workbench.cli.main import main
from workbench.sim.contract import CHECKS
from workbench.sim.registry import ControllerSpec
from workbench.sim.scenario import builtin_scenario

HERE = Path(__file__).resolve().parent
FATAL = HERE / "helpers" / "fatal_controllers.py"

SHORT = builtin_scenario("paper-case1").with_(duration=1.0, steady_start=0.5)

# 1-s deadlines on child processes, timers and kills: alone on the machine
pytestmark = pytest.mark.serial


def run_cli(argv: list[str]) -> tuple[int, str, str]:
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(out):
        rc = main(argv)
    return rc, out.getvalue(), err.getvalue()


@pytest.fixture
def quick_kill(monkeypatch) -> None:
    """A child that ignores its timer is killed 0.5 s after the deadline (default: seconds)."""
    monkeypatch.setattr("workbench.sim.isolation.deadline_grace", lambda d: 0.5)


def _check(cls: str, *extra: str) -> tuple[int, list[str], float]:
    start = time.monotonic()
    rc, out, err = run_cli(["check-controller", f"{FATAL}:{cls}", *extra])
    assert "Traceback" not in out + err, out + err
    return rc, out.strip().splitlines(), time.monotonic() - start


# --- check-controller -----------------------------------------------------------------------------


@pytest.mark.parametrize(
    "cls, where",
    [
        ("HangInInit", "hung in construction:"),
        ("HangInReset", "hung in reset during the reference runs:"),
        ("HangAtStep", f"hung in step {fatal.FAIL_STEP} (t = 0.2 s) during the reference runs:"),
    ],
)
def test_check_controller_ends_at_its_deadline_naming_where_the_controller_hung(
    cls: str, where: str
) -> None:
    rc, lines, took = _check(cls, "--deadline-s", "1")
    assert rc == 1
    fail = [ln for ln in lines if ln.startswith("FAIL")]
    assert len(fail) == 1 and fail[0].startswith("FAIL deadline: the controller " + where), lines
    assert "deadline 1 s was spent (stopped)" in fail[0]
    n = len(CHECKS)
    assert lines[-1].startswith(f"0/{n} checks passed; failed: deadline; {n} not run"), lines
    assert took < 30


def test_check_controller_kills_a_controller_that_no_signal_stops(quick_kill) -> None:
    rc, lines, took = _check("UnstoppableAtStep", "--deadline-s", "1")
    assert rc == 1
    (fail,) = [ln for ln in lines if ln.startswith("FAIL")]
    assert fail.startswith("FAIL deadline: the controller hung in a step during the reference")
    assert "did not respond to the stop signal" in fail and "process was killed" in fail
    assert took < 30


def test_check_controller_reports_a_controller_that_ends_its_process() -> None:
    rc, lines, _ = _check("ExitAtStep")
    assert rc == 1
    (fail,) = [ln for ln in lines if ln.startswith("FAIL")]
    assert fail == (
        "FAIL process: the controller ended its process (exit code 3) in a step during the "
        "reference runs; no further check was run"
    )


def test_check_controller_deadline_is_a_positive_number() -> None:
    for bad in ("0", "-1", "nan", "inf"):
        rc, _, err = run_cli(["check-controller", "tdc", "--deadline-s", bad])
        assert rc == 2 and err.count("\n") == 1 and "--deadline-s" in err, err


def test_check_controller_of_a_good_controller_still_passes_in_its_child_process() -> None:
    rc, out, err = run_cli(["check-controller", f"{FATAL}:Healthy"])
    assert rc == 0, out + err
    last = out.strip().splitlines()[-1]
    assert last.startswith(f"{len(CHECKS)}/{len(CHECKS)} checks passed (the checks do not cover")


# --- run ------------------------------------------------------------------------------------------


def _run(cls: str, *extra: str) -> tuple[int, str, str]:
    argv = ["run", "--scenario", "paper-case1", "--controller", f"{FATAL}:{cls}", *extra]
    rc, out, err = run_cli(argv)
    assert "Traceback" not in out + err, out + err
    return rc, out, err


@pytest.mark.parametrize(
    "cls, reason",
    [
        ("HangInInit", "the controller hung in construction: it had not returned when the run "
         "deadline 1 s was spent (stopped)"),
        ("HangInReset", "reset did not finish within the run deadline 1 s (stopped)"),
        ("HangAtStep", "the run did not finish within its deadline 1 s (stopped)"),
    ],
)  # fmt: skip
def test_the_run_deadline_covers_construction_reset_and_steps(cls: str, reason: str) -> None:
    start = time.monotonic()
    rc, out, _ = _run(cls, "--run-deadline-s", "1")
    assert rc == 1 and f": failed ({reason})" in out, out
    assert time.monotonic() - start < 30


def test_a_run_that_made_no_step_shows_no_metrics_of_its_initial_state() -> None:
    rc, out, _ = _run("HangInReset", "--run-deadline-s", "1")
    assert rc == 1 and "no control step was made" in out, out
    assert "RMS" not in out  # the initial error alone is no RMS of a run


def test_run_deadline_has_a_stated_default_and_must_be_positive(capsys) -> None:
    with pytest.raises(SystemExit):
        main(["run", "--help"])
    text = " ".join(capsys.readouterr().out.split())
    assert "--run-deadline-s" in text and "(default 600)" in text, text
    rc, _, err = run_cli(["run", "--controller", "tdc", "--run-deadline-s", "0"])
    assert rc == 2 and err.count("\n") == 1 and "--run-deadline-s" in err, err


def test_run_kills_a_controller_that_no_signal_stops(quick_kill) -> None:
    rc, out, err = _run("UnstoppableAtStep", "--run-deadline-s", "1")
    assert rc == 1
    assert "failed (the controller hung in a step: it had not returned when the run deadline" in out
    assert "process was killed" in out and err.strip() == (f"failed; controller from {FATAL}"), err


def test_run_survives_a_controller_that_ends_its_process() -> None:
    rc, out, _ = _run("ExitAtStep")
    assert rc == 1
    assert out.strip().endswith(
        "failed (the controller ended its process (exit code 3) in a step)"
    ), out
    rc, out, _ = _run("ExitAtStep", "--json")
    doc = json.loads(out)
    assert rc == 1 and doc["status"] == "failed" and "exit code 3" in doc["reason"]


def test_construction_in_this_process_is_bounded_by_the_run_deadline() -> None:
    """Built-in controllers run in this process: the same deadline holds for construction."""
    from workbench.cli.run_one import NoTrace, run_controller

    spec = ControllerSpec("hang_in_init")
    got = run_controller(f"{FATAL}:HangInInit", spec, True, SHORT, None, None, 0.5)
    assert isinstance(got, NoTrace) and "hung in construction" in got.reason


def test_a_built_in_controller_runs_in_this_process(monkeypatch) -> None:
    def no_child(*args, **kwargs):
        raise AssertionError("a built-in controller was run in a child process")

    monkeypatch.setattr("workbench.sim.isolation.call_in_child", no_child)
    rc, out, err = run_cli(["run", "--scenario", "paper-case1", "--controller", "tdc"])
    assert rc == 0 and ": ok" in out, err


def test_a_run_in_a_child_process_gives_the_same_numbers() -> None:
    from workbench.cli.run_one import run_controller

    spec = ControllerSpec("healthy_pd")
    here = run_controller(f"{FATAL}:Healthy", spec, True, SHORT, 3, None, 60.0)
    there = run_controller(f"{FATAL}:Healthy", spec, False, SHORT, 3, None, 60.0)
    assert here.status == there.status == "ok"
    np.testing.assert_array_equal(here.tau, there.tau)
    np.testing.assert_array_equal(here.eta, there.eta)
