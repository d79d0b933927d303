"""check-controller: passes on every built-in and the worked example, fails naming the check."""

from __future__ import annotations

import pytest

from tests.helpers import CONTRACT
from tests.helpers.controller_files import EXAMPLE
from workbench.cli.main import main
from workbench.sim.contract import CHECKS, check_controller
from workbench.sim.registry import BUILTINS, ControllerSpec, controller_entries, make_controller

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
