"""The paper's controllers: bounded tracking, noise-free accuracy, TDE robustness, EnKF vs KF."""

from __future__ import annotations

import numpy as np
import pytest

from controllers.base import ControlContext, ControllerError
from controllers.enkf_tde import EnKFTDEController, KFTDEController
from controllers.estimators import EnKFEstimator, KalmanEstimator
from controllers.linear import LinearController
from controllers.tdc import TDCController
from workbench.sim.metrics import run_metrics
from workbench.sim.noise import NOISE_FREE, NoiseCase
from workbench.sim.registry import ControllerSpec, make_controller
from workbench.sim.runner import run
from workbench.sim.scenario import builtin_scenario

# Steady-state (t >= 20 s) RMS bounds per axis, m: twice the worst of seeds 0-4 over noise
# cases 1-3 as measured when these tests were written (linear 1.22/10.06/2.79, tdc 0.60/1.02/
# 1.11, enkf_tde 0.65/1.14/1.03, kf_tde 0.62/1.03/1.10). A margin of 2x absorbs numerical
# differences across platforms; a broken law or estimator blows far past it.
STEADY_BOUNDS = {
    "linear": (2.5, 20.0, 5.6),
    "tdc": (1.2, 2.1, 2.3),
    "enkf_tde": (1.3, 2.3, 2.1),
    "kf_tde": (1.25, 2.1, 2.2),
}


@pytest.mark.parametrize("case", [1, 2, 3])
@pytest.mark.parametrize("name", sorted(STEADY_BOUNDS))
def test_bounded_tracking_error(name, case):
    scenario = builtin_scenario(f"paper-case{case}")
    for seed in range(5):
        trace = run(scenario, make_controller(ControllerSpec(name)), seed=seed)
        assert trace.status == "ok", (name, case, seed, trace.reason)
        assert trace.tau.shape == (scenario.n_steps, 3) and np.all(np.isfinite(trace.tau))
        m = run_metrics(trace)
        for axis, bound in zip("xyz", STEADY_BOUNDS[name], strict=True):
            assert m[f"rms_steady_{axis}"] < bound, (
                name,
                case,
                seed,
                axis,
                m[f"rms_steady_{axis}"],
            )


def _steady(trace) -> np.ndarray:
    m = run_metrics(trace)
    return np.array([m[f"rms_steady_{a}"] for a in "xyz"])


@pytest.mark.parametrize("controller", [TDCController, EnKFTDEController, KFTDEController])
def test_noise_free_tdc_tracks_within_5_mm(controller):
    tiny = NoiseCase(q=(1e-10,) * 3, r=(1e-10,) * 3)  # Q, R -> 0
    for noise in (NOISE_FREE, tiny):
        scenario = builtin_scenario("paper-case1").with_(noise=noise, noise_case=None)
        assert np.all(_steady(run(scenario, controller(), seed=0)) < 0.005)


@pytest.mark.parametrize("scale", [0.5, 2.0])
def test_tde_needs_only_m_rb(scale):
    """Added mass and drag scaled in the plant (controllers not told): TDC keeps < 1 cm.

    The linear controllers' error depends on the unknown parameters: with 2x drag it grows
    (measured: PD y 9.98 -> 14.3 m, mrb y 0.058 -> 0.118 m); with 0.5x it shrinks, since less
    drag is less to reject, but stays orders of magnitude above TDC's.
    """
    base = builtin_scenario("noise-free")
    mismatched = base.with_(added_mass_scale=scale, drag_scale=scale)
    tdc_exact = _steady(run(base, TDCController(), seed=0))
    tdc = _steady(run(mismatched, TDCController(), seed=0))
    assert np.all(tdc < 0.01), tdc
    assert np.all(np.abs(tdc - tdc_exact) < 1e-4)  # TDC does not notice the mismatch
    for form in ("pd", "mrb"):
        exact = _steady(run(base, LinearController(form=form), seed=0))
        off = _steady(run(mismatched, LinearController(form=form), seed=0))
        if scale > 1:
            assert np.all(off[:2] > 1.15 * exact[:2]), (form, exact, off)
        assert np.all(np.abs(off[:2] - exact[:2]) > 0.2 * exact[:2]), (form, exact, off)
        assert off[1] > 10 * tdc[1], (form, off, tdc)  # the sway ramp needs the drag model


def _context(q, r, rng) -> ControlContext:
    return ControlContext(
        T=0.01,
        m_rb=219.8,
        kp=np.array([19.0, 8, 3]),
        kd=np.array([37.0, 15, 4]),
        q=np.asarray(q, float),
        r=np.asarray(r, float),
        tau_max=np.full(3, np.inf),
        psi_c=0.0,
        n_steps=1000,
        rng=rng,
    )


def _estimate_sequence(estimator, q, r, n, seed=0):
    """Feed a synthetic velocity (a known prediction + truth noise) and collect v_hat."""
    data = np.random.default_rng(123)
    predictions = np.cumsum(data.normal(0, 0.01, (n, 3)), axis=0)
    truth = predictions + data.normal(0, np.sqrt(q), (n, 3))
    z = truth + data.normal(0, np.sqrt(r), (n, 3))
    estimator.reset(_context(q, r, np.random.default_rng(seed)))
    return np.array([estimator.update(z[k], predictions[k]) for k in range(n)])


Q1, R1 = (0.16, 0.04, 0.09), (0.64, 0.04, 1.0)  # noise case 1


def test_enkf_mean_gain_is_within_5_percent_of_kalman_gain():
    enkf = EnKFEstimator(n_ensemble=100)
    enkf.record_gains = True
    _estimate_sequence(enkf, Q1, R1, 5000)
    mean_gain = np.mean(enkf.gains, axis=0)
    kalman = np.array(Q1) / (np.array(Q1) + np.array(R1))
    np.testing.assert_allclose(np.diag(mean_gain), kalman, rtol=0.05)
    off = mean_gain - np.diag(np.diag(mean_gain))
    assert np.max(np.abs(off)) < 0.01  # cross-covariances average out


def test_enkf_estimate_converges_to_kalman_as_n_grows():
    kf = _estimate_sequence(KalmanEstimator(), Q1, R1, 400)
    gaps = []
    for n in (10, 100, 1000, 10000):
        enkf = _estimate_sequence(EnKFEstimator(n_ensemble=n, block=16), Q1, R1, 400)
        gaps.append(np.sqrt(np.mean((enkf - kf) ** 2)))
    assert all(b < a for a, b in zip(gaps, gaps[1:], strict=False)), gaps
    assert gaps[-1] < gaps[0] / 15  # sampling error ~ 1/sqrt(N): 1000x N -> ~30x smaller


@pytest.mark.parametrize("forecast", ["tde", "oracle", "printed"])
def test_fast_enkf_equals_the_reference_ensemble(forecast):
    scenario = builtin_scenario("paper-case2").with_(duration=10.0, steady_start=5.0)
    own = {"forecast": forecast}
    fast = run(scenario, EnKFTDEController(estimator_options=own), seed=5)
    ref = run(scenario, EnKFTDEController(estimator_options=own, implementation="reference"), 5)
    # the printed forecast diverges; rounding differences then grow with the state, so it is
    # compared over its first steps only
    n = min(fast.n_done, ref.n_done, 20 if forecast == "printed" else 10**9)
    np.testing.assert_allclose(fast.v_hat[:n], ref.v_hat[:n], rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(fast.tau[:n], ref.tau[:n], rtol=1e-12, atol=1e-9)


def test_printed_forecast_diverges_and_oracle_is_labelled():
    scenario = builtin_scenario("paper-case1")
    printed = run(scenario, EnKFTDEController(estimator_options={"forecast": "printed"}), seed=0)
    assert printed.status == "diverged" and not printed.used_oracle
    oracle = run(
        scenario.with_(duration=5.0, steady_start=2.0),
        EnKFTDEController(estimator_options={"forecast": "oracle"}),
    )
    assert oracle.used_oracle and oracle.status == "ok"


def test_literal_reading_of_eq15_is_unstable():
    trace = run(builtin_scenario("noise-free"), TDCController(reading="literal"), seed=0)
    assert trace.status == "diverged"


def test_controllers_never_see_the_true_state():
    seen = []

    class Spy(TDCController):
        def step(self, obs):
            seen.append(obs)
            return super().step(obs)

    trace = run(builtin_scenario("paper-case1").with_(duration=1.0, steady_start=0.5), Spy(), 0)
    assert all(o.oracle_v_prev is None for o in seen)
    assert not np.allclose(np.array([o.z for o in seen]), trace.nu[:-1])  # noisy, not the truth


@pytest.mark.parametrize(
    ("options", "fragment"),
    [
        ({"estimator_options": {"n_ensemble": 1}}, "n_ensemble"),
        ({"estimator_options": {"n_ensemble": "many"}}, "n_ensemble"),
        ({"estimator_options": {"forecast": "psychic"}}, "forecast"),
        ({"ensemble": 5}, "unknown option 'ensemble'"),
        ({"reading": "velocityish"}, "reading"),
    ],
)
def test_bad_options_name_the_field(options, fragment):
    with pytest.raises(ControllerError, match=fragment):
        EnKFTDEController(**options)


def test_drawn_statistics_enkf_has_the_same_distribution():
    """Drawing only (mean, Wishart scatter) gives gains distributed like the full ensemble's."""
    stats = {}
    for impl in ("fast", "drawn_statistics"):
        enkf = EnKFEstimator(n_ensemble=50, implementation=impl)
        enkf.record_gains = True
        estimates = _estimate_sequence(enkf, Q1, R1, 6000, seed=9)
        gains = np.array(enkf.gains)
        stats[impl] = (gains.mean(axis=0), gains.std(axis=0), estimates)
    kf = _estimate_sequence(KalmanEstimator(), Q1, R1, 6000)
    (m_f, s_f, e_f), (m_s, s_s, e_s) = stats["fast"], stats["drawn_statistics"]
    np.testing.assert_allclose(m_s, m_f, atol=0.01)  # standard errors ~ s / sqrt(6000) ~ 1e-3
    np.testing.assert_allclose(s_s, s_f, rtol=0.06, atol=2e-3)
    # and the estimates scatter around the Kalman estimate by the same amount
    gap_f, gap_s = np.std(e_f - kf, axis=0), np.std(e_s - kf, axis=0)
    np.testing.assert_allclose(gap_s, gap_f, rtol=0.08)
