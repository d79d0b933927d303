"""The EnKF-TDE fast path (plain floats, moments and gains a stack of steps at a time) against
the full-ensemble reference, literally as section 3.3 writes it: the same draws from the same
stream, so the same estimates to 1e-12 on every noise case, run alone or in a batch of seeds."""

from __future__ import annotations

import numpy as np
import pytest

from controllers.enkf_tde import EnKFTDEController
from controllers.tdc import TDCController
from workbench.sim.batch import run_batch
from workbench.sim.runner import run
from workbench.sim.scenario import builtin_scenario

CASES = ("paper-case1", "paper-case2", "paper-case3", "noise-free")
SEEDS = [0, 1, 5]


def short(name: str, duration: float = 8.0):
    return builtin_scenario(name).with_(duration=duration, steady_start=duration / 2)


def assert_within_1e12(fast, reference) -> None:
    """Estimates and positions to 1e-12; the command to 1e-12 of its scale (tau is M_RB / T
    times a velocity difference, so an estimate's last bit is worth M_RB / T of it)."""
    assert fast.status == reference.status == "ok"
    for name in ("v_hat", "eta_hat", "eta", "nu"):
        a, b = getattr(fast, name), getattr(reference, name)
        np.testing.assert_allclose(a, b, rtol=0, atol=1e-12, err_msg=name)
    scale = max(1.0, float(np.abs(reference.tau).max()))
    np.testing.assert_allclose(fast.tau, reference.tau, rtol=0, atol=1e-12 * scale)


@pytest.mark.parametrize("case", CASES)
def test_fast_path_equals_the_reference_serial(case) -> None:
    sc = short(case)
    for seed in SEEDS:
        fast = run(sc, EnKFTDEController(), seed)
        reference = run(sc, EnKFTDEController(implementation="reference"), seed)
        assert_within_1e12(fast, reference)


@pytest.mark.parametrize("case", CASES)
def test_fast_path_equals_the_reference_batched(case) -> None:
    sc = short(case)
    batched = run_batch(sc, EnKFTDEController, SEEDS)
    for seed, trace in zip(SEEDS, batched, strict=True):
        assert trace.batched
        reference = run(sc, EnKFTDEController(implementation="reference"), seed)
        assert_within_1e12(trace, reference)


def test_the_float_law_clips_exactly_as_the_numpy_law() -> None:
    """A low force limit saturates most steps: the plain-float clip (written out as the
    builtins min and max compare) gives the numpy law's command bit for bit."""
    sc = short("paper-case1").with_(tau_max=40.0)
    fast = run(sc, TDCController(), 3)
    reference = run(sc, TDCController(implementation="reference"), 3)
    assert np.mean(np.abs(reference.tau) == 40.0) > 0.2  # the limit is hit
    for name in ("tau", "v_hat", "eta_hat", "eta"):
        np.testing.assert_array_equal(getattr(fast, name), getattr(reference, name), name)


def test_a_copied_filter_mid_run_goes_on_like_the_original() -> None:
    """The fast filter keeps views of its draw buffers; a deep copy (or a pickle) rebuilds them
    on its own copies, so the copy and the original draw and estimate alike, independently."""
    import copy
    import pickle

    from controllers.estimators import EnKFEstimator

    class Ctx:
        q, r = np.array([0.16, 0.04, 0.09]), np.array([0.64, 0.04, 1.0])
        rng = np.random.default_rng(4)

    enkf = EnKFEstimator(gain_steps=8)
    enkf.reset(Ctx())
    z, prediction = [0.3, -0.1, 0.2], [0.25, -0.05, 0.1]
    for _ in range(13):  # mid-stack, the next stack partly drawn
        enkf.update_floats(z, prediction)
    copies = [copy.deepcopy(enkf), pickle.loads(pickle.dumps(enkf))]
    for _ in range(30):
        expected = enkf.update_floats(z, prediction)
        for other in copies:
            assert other.update_floats(z, prediction) == expected


def test_a_seed_batched_equals_it_alone_bit_for_bit() -> None:
    """The serial and the batched filter compute their moments and gains with one compiled
    step function (controllers.enkf_kernel), so a seed's batched run is its serial run exactly."""
    sc = short("paper-case2", 3.0)
    batched = run_batch(sc, EnKFTDEController, SEEDS)
    for seed, trace in zip(SEEDS, batched, strict=True):
        assert trace.batched
        alone = run(sc, EnKFTDEController(), seed)
        for name in ("v_hat", "eta_hat", "eta", "nu", "tau"):
            np.testing.assert_array_equal(getattr(trace, name), getattr(alone, name), name)


class _Switching:
    """EnKF-TDE whose filter records its gains over steps 50..119 (those steps leave the
    compiled step for the plain-float one) and whose runs see a position fix at step 200
    (likewise), so the law hands its state between the two paths mid-stack."""

    name = "switching"

    def __init__(self, compiled: bool) -> None:
        self.inner = EnKFTDEController(estimator_options={"gain_steps": 16})
        if not compiled:
            self.inner._kernel = None  # the plain-float path throughout

    def reset(self, ctx) -> None:
        self.inner.reset(ctx)

    def step(self, obs):
        if obs.k in (50, 120):
            self.inner.estimator.record_gains = obs.k == 50
        if obs.k == 200:
            obs = obs._replace(eta_fix=np.asarray(self.inner.estimate()[0]) + 0.01)
        return self.inner.step(obs)

    def estimate(self):
        return self.inner.estimate()


def test_the_compiled_step_hands_over_to_the_plain_float_one_bit_for_bit() -> None:
    """The filter's update and the law as one compiled call (controllers.tdc_kernel) give the
    plain-float path's numbers bit for bit, switching back and forth between them mid-run."""
    sc = short("paper-case2", 3.0)
    compiled = _Switching(True)
    a = run(sc, compiled, 2)
    b = run(sc, _Switching(False), 2)
    assert compiled.inner._compiled and compiled.inner.estimator.gains  # both paths were taken
    for name in ("v_hat", "eta_hat", "eta", "nu", "tau"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name), name)
