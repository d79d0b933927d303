"""The built-in MPC passes check-controller for every allowed prediction model, and declares
the nominal model exactly when its options make it read one (a per-instance declaration)."""

from __future__ import annotations

import typing

import pytest

from controllers.mpc import MPCController, Options
from workbench.cli.main import main
from workbench.sim.contract import CHECKS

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
