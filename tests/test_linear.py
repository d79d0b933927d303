"""The linear law's plain-float fast path equals its numpy reference path."""

from __future__ import annotations

import numpy as np
import pytest

from controllers.linear import LinearController
from workbench.sim.runner import run
from workbench.sim.scenario import builtin_scenario

CASES = ["paper-case1", "paper-case2", "paper-case3", "noise-free"]


@pytest.mark.parametrize("estimator", ["raw", "kf"])
@pytest.mark.parametrize("form", ["pd", "mrb"])
@pytest.mark.parametrize("case", CASES)
def test_fast_path_equals_reference(case: str, form: str, estimator: str) -> None:
    scenario = builtin_scenario(case)
    opts = {"form": form, "estimator": estimator}
    fast = run(scenario, LinearController(**opts), seed=2)
    ref = run(scenario, LinearController(**opts, implementation="reference"), seed=2)
    assert fast.status == ref.status == "ok"
    for name in ("eta", "tau", "eta_hat", "v_hat"):
        np.testing.assert_allclose(
            getattr(fast, name), getattr(ref, name), rtol=0, atol=1e-12, err_msg=name
        )


def test_fast_path_is_the_default_and_psi_c_is_honoured() -> None:
    assert LinearController().options.implementation == "fast"
    scenario = builtin_scenario("paper-case1").with_(duration=10.0, steady_start=5.0, psi_c=0.6)
    fast = run(scenario, LinearController(form="mrb", estimator="kf"), seed=1)
    ref = run(scenario, LinearController(form="mrb", estimator="kf", implementation="reference"), 1)
    np.testing.assert_allclose(fast.tau, ref.tau, rtol=0, atol=1e-9)
