"""check-controller: passes on every built-in and the worked example, fails naming the check."""

from __future__ import annotations

import warnings

import pytest

from tests.helpers import CONTRACT, FAULTY
from tests.helpers.controller_files import EXAMPLE
from workbench.cli.main import main
from workbench.sim.contract import CHECKS, DURATION, NEEDS, check_controller, short_scenario
from workbench.sim.registry import BUILTINS, ControllerSpec, controller_entries, make_controller
from workbench.sim.scenario import builtin_scenario

BAD = CONTRACT


def checks_of(text: str) -> dict:
    entries = controller_entries([text])
    name = next(e.name for e in entries.values() if e.origin == text or e.name == text)
    return {
        c.name: c for c in check_controller(lambda: make_controller(ControllerSpec(name), entries))
    }


@pytest.mark.serial  # the step-time check bounds wall-clock percentiles by the sampling period
@pytest.mark.parametrize("spec", [*BUILTINS, f"{EXAMPLE}:SlidingMode"])
def test_passes_on_builtins_and_the_example(spec: str, capsys) -> None:
    rc = main(["check-controller", spec])
    lines = capsys.readouterr().out.strip().splitlines()
    assert rc == 0, lines
    assert [line.split()[1] for line in lines[:-1]] == list(CHECKS)
    assert all(line.startswith("PASS ") for line in lines[:-1])


def test_an_oracle_reader_that_declares_it_passes() -> None:
    entries = controller_entries()
    checks = check_controller(
        lambda: make_controller(
            ControllerSpec("enkf_tde", {"estimator_options": {"forecast": "oracle"}}), entries
        )
    )
    assert all(c.ok for c in checks), [c.line() for c in checks]


@pytest.mark.parametrize(
    "cls, failing, words",
    [
        ("ClassState", "class-state", "shared"),
        ("NoResetHistory", "reset", "reset does not clear history"),
        ("WrongShapeCase3", "shape", "noise case 3"),
        ("SneakyOracle", "oracle", "does not declare needs_oracle"),
        ("ClaimsOracle", "oracle", "do not depend on"),
    ],
)
def test_fails_naming_the_check(cls: str, failing: str, words: str, capsys) -> None:
    rc = main(["check-controller", f"{BAD}:{cls}"])
    lines = capsys.readouterr().out.strip().splitlines()
    assert rc == 1
    fail = [line for line in lines if line.startswith(f"FAIL {failing}:")]
    assert fail and words in fail[0], lines
    assert "failed: " in lines[-1] and failing in lines[-1]


def test_the_good_twin_passes_everything() -> None:
    checks = checks_of(f"{BAD}:GoodPD")
    assert all(c.ok for c in checks.values()), [c.line() for c in checks.values()]


def test_bad_spec_is_a_one_line_user_error(capsys) -> None:
    assert main(["check-controller", "tdcc"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "did you mean 'tdc'" in err[0]


# --- one cause, one FAIL; runs as long as the paper's transient ---------------------------------

FAULTY_FILE = FAULTY


def _lines(spec: str, duration: float) -> list[str]:
    checks = checks_of_on(spec, short_scenario(1, duration))
    return [c.line() for c in checks]


def checks_of_on(text: str, scenario) -> list:
    entries = controller_entries([text])
    name = next(e.name for e in entries.values() if e.origin == text)
    return check_controller(lambda: make_controller(ControllerSpec(name), entries), scenario)


@pytest.mark.parametrize(
    ("spec", "failing", "words"),
    [
        (f"{BAD}:ClassState", "class-state", "state is shared"),
        (f"{BAD}:ModuleCounter", "module-state", "_steps_taken in contract_controllers.py"),
        (f"{BAD}:GlobalRandom", "module-state", "global random state (numpy.random)"),
        (f"{BAD}:WallClockGap", "wall-clock", "depend on the wall clock"),
        (f"{BAD}:UnseededGlobalRandom", "module-state", "draw from ctx.rng"),
        (f"{BAD}:OwnGenerator", "determinism", "draw every random number from ctx.rng"),
        (f"{FAULTY_FILE}:ComplexStep", "shape", "complex numbers"),
        (f"{FAULTY_FILE}:EstimateRaises", "shape", "estimate() raised LookupError"),
        (f"{FAULTY_FILE}:NaNAtStep", "shape", "non-finite command"),
    ],
    ids=lambda v: str(v).rsplit(":", 1)[-1],
)
def test_a_contract_breaker_gets_one_fail_naming_its_cause(spec, failing, words) -> None:
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # a ComplexWarning (or any other) would fail the test
        lines = _lines(spec, 2.0)
    fails = [line for line in lines if line.startswith("FAIL ")]
    assert len(fails) == 1 and fails[0].startswith(f"FAIL {failing}: "), lines
    assert words in fails[0], fails
    assert all(line.startswith(("PASS ", "SKIP ")) for line in lines if line not in fails)
    skipped = [line for line in lines if line.startswith("SKIP ")]
    assert all("not checked: " in line for line in skipped), skipped


@pytest.mark.parametrize(
    ("cls", "words"),
    [
        ("TwoForces", "step returned shape (2,), expected (3,)"),
        ("RaggedList", "list, not an array"),
    ],
)
def test_a_wrong_shape_is_named_on_every_check_and_no_comparison_passes(cls, words) -> None:
    """A command of the wrong shape from the first step: `shape` fails on the first line, and
    no comparison passes on runs that gave no command to compare; no numpy message."""
    lines = _lines(f"{BAD}:{cls}", 1.0)
    assert lines[0].startswith("FAIL shape: noise case 1: failed at t = 0 s: "), lines
    assert words in lines[0], lines
    assert [line for line in lines if line.startswith("FAIL ")] == [lines[0]]
    compared = [line for line in lines if line.split()[1].rstrip(":") in NEEDS]
    assert len(compared) == len(NEEDS), lines
    assert all(line.startswith("SKIP ") and words in line for line in compared), compared
    assert not any("inhomogeneous" in line or "array element" in line for line in lines)


def test_the_default_runs_are_as_long_as_the_papers_transient(capsys) -> None:
    """A law that goes wrong after 5 s passed the old 2-s runs; the default runs see it."""
    assert builtin_scenario("paper-case1").steady_start == DURATION
    assert not any(line.startswith("FAIL") for line in _lines(f"{BAD}:LateNaN", 2.0))
    rc = main(["check-controller", f"{BAD}:LateNaN"])
    lines = capsys.readouterr().out.strip().splitlines()
    assert rc == 1
    assert lines[0].startswith("FAIL shape: noise case 1: failed at t = 5 s"), lines
    assert lines[-1].startswith("7/9 checks passed; failed: shape; not checked: step-time")


def test_the_summary_says_what_no_check_covers(capsys) -> None:
    rc = main(["check-controller", f"{BAD}:GoodPD", "--duration", "1"])
    last = capsys.readouterr().out.strip().splitlines()[-1]
    assert rc == 0 and last.startswith(f"{len(CHECKS)}/{len(CHECKS)} checks passed")
    assert "the checks do not cover: runs longer than 1 s" in last and "batch version" in last
