"""The built-in MPC passes check-controller for every allowed prediction model, keeps the
contract for every value of every option with a closed set of values (backends, estimators,
prediction models, previews, implementations, weight scalings), and declares the nominal model
exactly when its options make it read one (a per-instance declaration)."""

from __future__ import annotations

import typing

import pytest

from controllers.estimator_registry import estimator_names
from controllers.mpc import MPCController, Options
from controllers.qp_backends import backend_names
from workbench.cli.main import main
from workbench.sim.contract import CHECKS, check_controller, short_scenario
from workbench.sim.registry import ControllerSpec, make_controller

PREDICTION_MODELS = typing.get_args(typing.get_type_hints(Options)["prediction_model"])


def test_the_allowed_values_are_read_from_the_options() -> None:
    assert set(PREDICTION_MODELS) == {"nominal", "mrb"}


@pytest.mark.serial  # check-controller's step-time check bounds wall-clock percentiles by T
@pytest.mark.parametrize("model", PREDICTION_MODELS)
def test_check_controller_passes_for_every_prediction_model(model: str, capsys) -> None:
    rc = main(["check-controller", "mpc", "--controller-opt", f"prediction_model={model}"])
    lines = capsys.readouterr().out.strip().splitlines()
    assert rc == 0, lines
    assert [line.split()[1] for line in lines[:-1]] == list(CHECKS)
    nominal = next(line for line in lines if line.split()[1] == "nominal-model")
    assert f"needs_nominal_model = {model == 'nominal'}" in nominal


@pytest.mark.parametrize(
    ("options", "declared"),
    [
        ({}, True),
        ({"prediction_model": "mrb"}, False),
        # an estimator that forecasts through the nominal model needs it whatever the law's model
        ({"prediction_model": "mrb", "estimator": "enkf_classic"}, True),
    ],
)
def test_the_declaration_is_per_instance(options: dict, declared: bool) -> None:
    a, b = MPCController(**options), MPCController()
    assert a.needs_nominal_model is declared
    assert b.needs_nominal_model is True  # one instance's options do not leak into another
    assert "needs_nominal_model" not in vars(MPCController)


def _closed_values() -> list[dict]:
    """Every value of every MPC option with a closed set of values, one option at a time, and
    the prediction model crossed with every estimator (their declarations interact)."""
    hints = typing.get_type_hints(Options)
    cases: list[dict] = []
    for name, hint in hints.items():
        if typing.get_origin(hint) is typing.Literal:
            cases += [{name: value} for value in typing.get_args(hint)]
    cases += [{"weight_scaling": w} for w in ("si", "span", "50")]
    cases += [{"backend": b} for b in backend_names()]
    cases += [
        {"prediction_model": m, "estimator": e}
        for m in PREDICTION_MODELS
        for e in estimator_names()
    ]
    return cases


@pytest.mark.parametrize(
    "options", _closed_values(), ids=lambda o: ",".join(f"{k}={v}" for k, v in o.items())
)
def test_the_contract_holds_for_every_closed_option_value(options: dict) -> None:
    """The contract's comparisons (step-time aside: a wall-clock bound, checked serially above)
    on a short run of each option value."""
    checks = check_controller(
        lambda: make_controller(ControllerSpec("mpc", options)), short_scenario(1, 2.0)
    )
    failed = [c.line() for c in checks if not c.ok and c.name != "step-time"]
    assert not failed, failed
