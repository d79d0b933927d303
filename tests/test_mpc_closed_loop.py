"""The predictive controller in the closed loop: the input limit holds, tracking converges,
implementation details leave the numbers alone, bad options name their field, and every
casadi solver reports its solve time."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from controllers.base import ControllerError, Observation
from controllers.mpc import MPCController
from tests.helpers.estimators import small_ensemble
from workbench.sim.metrics import run_metrics
from workbench.sim.reference import StepReference
from workbench.sim.registry import (
    ControllerSpec,
    builtin_entries,
    make_controller,
    options_from_text,
)
from workbench.sim.runner import control_context, run
from workbench.sim.scenario import builtin_scenario
from workbench.sim.streams import streams


def short(scenario, duration: float):
    """The scenario cut to `duration` s (steady-state window moved inside it)."""
    return replace(
        scenario, duration=duration, steady_start=min(scenario.steady_start, duration / 2)
    )


# --- (2) the input limit ------------------------------------------------------------------------


def check_limit(trace, limit: float = 300.0) -> None:
    assert trace.status == "ok", trace.reason
    assert len(trace.tau) > 0
    assert float(np.max(np.abs(trace.tau))) <= limit


@pytest.mark.parametrize(
    ("scenario", "options"),
    [
        ("paper-case1-mpc", {}),
        ("paper-case2-mpc", {"backend": "osqp"}),
        ("paper-case3-mpc", {"estimator": "raw", "prediction_model": "mrb"}),
        ("noise-free", {"backend": "casadi", "solver": "qpoases"}),
    ],
)
def test_input_limit_holds_at_every_step(scenario, options):
    sc = builtin_scenario(scenario)
    sc = short(sc, min(sc.duration, 40.0))
    ctrl = MPCController(**options)
    trace = run(sc, ctrl, seed=1)
    check_limit(trace)
    assert ctrl.info()["solver_failures"] == 0
    assert run_metrics(trace)["saturation"] > 0  # the 5 m heave step saturates at the start


def test_a_demanding_reference_activates_the_limit_and_it_holds():
    sc = replace(
        builtin_scenario("noise-free"),
        reference=StepReference(target=(20.0, -20.0, 20.0)),
        duration=30.0,
    )
    ctrl = MPCController()
    trace = run(sc, ctrl, seed=0)
    check_limit(trace)
    # the unconstrained first move asks for far more than 300 N ...
    mpc = ctrl.mpc
    x0, zero = np.zeros(6), np.zeros(3)
    q, _, _ = mpc.qp_vectors(x0, zero, np.array([20.0, -20.0, 20.0]), zero, zero)
    demand = mpc.scale * np.linalg.solve(mpc.P, -q)[:3]
    assert np.all(np.abs(demand) > 300.0), demand
    # ... so the constraint is active (exactly at the limit) for a long stretch, never beyond
    at_limit = np.isclose(np.abs(trace.tau), 300.0, rtol=0, atol=1e-9)
    assert at_limit.any(axis=1).mean() > 0.1
    np.testing.assert_allclose(np.abs(trace.tau[0]), 300.0, rtol=0, atol=1e-9)


def test_a_tighter_thruster_limit_of_the_scenario_wins():
    sc = replace(short(builtin_scenario("paper-case1-mpc"), 20.0), tau_max=150.0)
    ctrl = MPCController()
    trace = run(sc, ctrl, seed=0)
    check_limit(trace, 150.0)
    assert ctrl.tau_limit == 150.0 and trace.tau_limit == 150.0
    assert np.isclose(np.max(np.abs(trace.tau)), 150.0)


# --- (3) noise-free tracking ----------------------------------------------------------------------

# Steady-state (t >= 20 s) RMS per axis over the paper's 80-s MPC run, noise-free, default options:
# measured 0.0378 / 0.0917 / 0.0241 m (the error left by the quadratic drag the linear model
# lacks: a sine lag in x, a constant 52 N drag deficit at 0.4 m/s in y, and a slowly decaying
# heave oscillation after the 5 m step). Bound = 1.5 x measured: a changed weight or model moves
# these by far more (`si` weights give 1.5 / 21.6 / 7.2 m), round-off and platforms do not.
NOISE_FREE_STEADY = (0.0378, 0.0917, 0.0241)
MARGIN = 1.5


def test_noise_free_tracking_converges():
    sc = replace(builtin_scenario("noise-free"), duration=80.0)
    ctrl = MPCController()
    trace = run(sc, ctrl, seed=0)
    check_limit(trace)
    m = run_metrics(trace)
    for axis, measured in zip("xyz", NOISE_FREE_STEADY, strict=True):
        assert m[f"rms_steady_{axis}"] <= MARGIN * measured, (axis, m[f"rms_steady_{axis}"])
    # converging, not just bounded: the last 20 s are better than the 20 s after the start-up
    err = np.abs(trace.eta_r - trace.eta)
    t = trace.t
    late, early = err[t >= 60.0], err[(t >= 20.0) & (t < 40.0)]
    assert np.all(late.max(axis=0) <= early.max(axis=0) + 1e-12)
    info = ctrl.info()
    assert info["solver_failures"] == 0 and info["solves"] == 400
    assert info["solver_time_ns_mean"] > 0


def test_set_point_is_reached_exactly_without_noise():
    """At rest the quadratic drag vanishes, so the nominal linear model is exact there and the
    MPC's fixed point has zero error: the set-point error must go to ~0, not just stay bounded.
    (Sway and heave settle slowly, a decaying ~30-s oscillation: measured 2e-3 / 5e-3 m at
    60 s, 1e-4 / 3e-4 m at 100 s.)"""
    sc = replace(
        builtin_scenario("noise-free"),
        reference=StepReference(target=(1.0, -1.0, 2.0)),
        duration=100.0,
    )
    trace = run(sc, MPCController(), seed=0)
    check_limit(trace)
    assert np.abs(trace.eta_r[-1] - trace.eta[-1]).max() < 1e-3


# --- implementation details that must not change results -----------------------------------------


@pytest.mark.parametrize(
    ("estimator", "psi_c"), [("kf", 0.0), ("raw", 0.0), ("enkf", 0.0), ("kf", 0.6)]
)
def test_fast_path_equals_reference_path(estimator, psi_c):
    sc = replace(short(builtin_scenario("paper-case1-mpc"), 10.0), psi_c=psi_c)
    opts = {"estimator": estimator, "estimator_options": small_ensemble(estimator)}
    fast = run(sc, MPCController(**opts), seed=3)
    ref = run(sc, MPCController(**opts, implementation="reference"), seed=3)
    assert run_metrics(fast)["saturation"] > 0  # the comparison covers clipped moves too
    np.testing.assert_allclose(fast.tau, ref.tau, rtol=0, atol=1e-9)
    np.testing.assert_allclose(fast.eta_hat, ref.eta_hat, rtol=0, atol=1e-12)
    np.testing.assert_allclose(fast.v_hat, ref.v_hat, rtol=0, atol=1e-12)


def _obs(k: int, T: float) -> Observation:
    r, zero = np.array([0.0, 1.0, 5.0]), np.zeros(3)
    return Observation(k, k * T, zero, r, zero, zero, r, zero, zero)


@pytest.mark.parametrize("implementation", ["fast", "reference"])
def test_failed_solve_uses_the_shifted_previous_plan_and_is_counted(implementation):
    sc = builtin_scenario("noise-free")
    ctrl = MPCController(implementation=implementation)
    ctrl.reset(control_context(sc, ctrl, streams(0)["controller"]))
    period, T = ctrl.decision_period, sc.T
    real = ctrl._solve  # the controller's single entry to its backend
    nan = np.full(ctrl.mpc.n, np.nan)
    taus, k = [], 0
    for decision in range(7):
        if decision == 3:  # the plan made at decision 2, the last successful one
            plan_base = np.array(ctrl.plan_base, float)
            plan_w = np.array(ctrl.plan_moves)
        if decision in (3, 4, 5, 6):
            ctrl._solve = lambda: (nan, False, None)
        for _ in range(period):
            tau = ctrl.step(_obs(k, T))
            if k % period == 0:
                taus.append(np.array(tau))
            k += 1
        ctrl._solve = real
    # the plan made at decision 2 (its base is the command before it, its moves its solution)
    plan = plan_base + ctrl.mpc.scale * np.cumsum(plan_w.reshape(ctrl.mpc.nc, 3), axis=0)
    plan = np.clip(plan, -300, 300)
    np.testing.assert_allclose(taus[2], plan[0], atol=1e-12)
    np.testing.assert_allclose(taus[3], plan[1], atol=1e-12)
    np.testing.assert_allclose(taus[4], plan[2], atol=1e-12)
    np.testing.assert_allclose(taus[5], plan[3], atol=1e-12)
    np.testing.assert_allclose(taus[6], plan[3], atol=1e-12)  # held past the control horizon
    info = ctrl.info()
    assert info["solver_failures"] == 4 and info["solves"] == 7


# --- (5) bad options ---------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("options", "field"),
    [
        ({"horizon": 0}, "horizon"),
        ({"control_horizon": 11}, "control_horizon"),
        ({"control_horizon": 0}, "control_horizon"),
        ({"tau_limit": -1.0}, "tau_limit"),
        ({"ts": 0.0}, "ts"),
        ({"rc": 0.0}, "rc"),
        ({"qc": -1.0}, "qc"),
        ({"weight_scaling": "imperial"}, "weight_scaling"),
        ({"weight_scaling": "-3"}, "weight_scaling"),
        ({"prediction_model": "exact"}, "prediction_model"),
        ({"backend": "gurobi"}, "backend"),
        ({"backend": "casadi", "solver": "highs"}, "solver"),
        ({"backend": "qpsolvers", "solver": "mosek"}, "solver"),
        ({"estimator": "ukf"}, "estimator"),
        ({"horizon": "ten"}, "horizon"),
        ({"np_": 10}, "np_"),
    ],
)
def test_bad_options_name_the_field(options, field):
    with pytest.raises(ControllerError, match=field):
        MPCController(**options)


def test_ts_not_a_multiple_of_T_is_rejected_at_reset():
    ctrl = MPCController(ts=0.015)
    sc = builtin_scenario("paper-case1-mpc")
    with pytest.raises(ControllerError, match="ts"):
        ctrl.reset(control_context(sc, ctrl, streams(0)["controller"]))


def test_options_from_strings_and_the_registry():
    texts = {"horizon": "12", "weight_scaling": "600", "backend": "osqp"}  # --controller-opt
    ctrl = make_controller(
        ControllerSpec("mpc", options_from_text(builtin_entries()["mpc"], texts))
    )
    assert ctrl.options.horizon == 12 and ctrl.options.backend == "osqp"
    trace = run(short(builtin_scenario("paper-case1-mpc"), 4.0), ctrl, seed=0)
    check_limit(trace)
    assert trace.decision_period == 20


@pytest.mark.parametrize("solver", ["daqp", "qpoases", "qrqp", "osqp"])
def test_every_casadi_solver_reports_its_solve_time(solver):
    """casadi's stats time daqp and qpOASES; for qrqp and osqp (which casadi leaves untimed
    through Function.buffer()) the buffered call is clocked: a time for every casadi solver."""
    sc = builtin_scenario("paper-case1").with_(duration=1.0, steady_start=0.5)
    ctrl = MPCController(backend="casadi", solver=solver)
    run(sc, ctrl, seed=0)
    info = ctrl.info()
    assert info["solves"] == 5 and info["solver_failures"] == 0
    assert info["solver_time_ns_mean"] > 0
