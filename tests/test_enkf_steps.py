"""The EnKF fast path draws its normals one step ahead at a time: same numbers, no long steps."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from controllers.enkf_tde import EnKFTDEController
from workbench.sim.runner import run
from workbench.sim.scenario import builtin_scenario

# Recorded from the code that drew 128 steps of normals at once (seed 0, 100 s of paper-case1,
# N = 100): the last estimate, the last position and the sum of all commands. Compared to
# 1e-12, not bit for bit: BLAS picks its kernels by CPU, and an AMD EPYC gives other last bits
# than the machine these were recorded on (the same draws, the same filter).
GOLDEN = {
    "fast": (
        [-0.8366251066106861, 0.6388098215142469, -0.2529049085789626],
        [-0.15409320206151342, 41.008210301031525, 6.262311674578889],
        1571348.876398665,
    ),
    "drawn_statistics": (
        [-0.9233598286765023, 0.6172317903574037, -0.33968020701321766],
        [0.06005170897003512, 41.03920607631796, 5.576489001672441],
        1507439.7103447595,
    ),
}


def test_normals_are_the_same_drawn_at_once_or_step_by_step():
    at_once = np.random.default_rng(7).standard_normal((40, 2, 100, 3))
    rng = np.random.default_rng(7)
    by_step = np.empty_like(at_once)
    for k in range(40):
        rng.standard_normal(out=by_step[k])
    np.testing.assert_array_equal(by_step, at_once)


@pytest.fixture(scope="module")
def runs() -> dict[str, object]:
    sc = builtin_scenario("paper-case1")
    return {
        "fast": run(sc, EnKFTDEController(), seed=0),
        "reference": run(sc, EnKFTDEController(implementation="reference"), seed=0),
        "drawn_statistics": run(sc, EnKFTDEController(implementation="drawn_statistics"), seed=0),
    }


@pytest.mark.parametrize("impl", ["fast", "drawn_statistics"])
def test_100_s_run_equals_the_numbers_recorded_before(runs, impl):
    trace = runs[impl]
    v_hat, eta, tau_sum = GOLDEN[impl]
    assert trace.status == "ok"
    np.testing.assert_allclose(trace.v_hat[-1], v_hat, rtol=0, atol=1e-12)
    np.testing.assert_allclose(trace.eta[-1], eta, rtol=0, atol=1e-12)
    assert float(trace.tau.sum()) == pytest.approx(tau_sum, rel=1e-12, abs=0)


def test_100_s_run_equals_the_full_ensemble_reference(runs):
    fast, ref = runs["fast"], runs["reference"]
    for name in ("eta", "tau", "eta_hat", "v_hat"):
        np.testing.assert_allclose(getattr(fast, name), getattr(ref, name), rtol=0, atol=1e-9)
    np.testing.assert_allclose(fast.v_hat, ref.v_hat, rtol=0, atol=1e-12)


def test_gain_steps_do_not_change_a_single_number(runs):
    """Gains computed 1, 7 or 1000 steps at a time: the same stream, the same arithmetic."""
    sc = builtin_scenario("paper-case1")
    for steps in (1, 7, 1000):
        controller = EnKFTDEController()
        estimator = controller.estimator
        estimator.options = dataclasses.replace(estimator.options, gain_steps=steps)
        trace = run(sc, controller, seed=0)
        for name in ("eta", "tau", "eta_hat", "v_hat"):
            np.testing.assert_array_equal(getattr(trace, name), getattr(runs["fast"], name))
