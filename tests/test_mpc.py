"""The predictive controller: backends agree, the input limit holds, tracking converges,
and the condensed QP equals independent ground truth (stepped model, expm, least squares)."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
import scipy.linalg

from controllers.base import ControllerError, Observation
from controllers.mpc import MPCController, Options
from controllers.mpc_condense import AxisModel, build_condensed, discretise, zoh_integrals
from controllers.qp_backends import EXACT, all_backend_pairs, make_backend
from tests.helpers.estimators import small_ensemble
from workbench.sim.metrics import run_metrics
from workbench.sim.reference import StepReference
from workbench.sim.registry import (
    ControllerSpec,
    builtin_entries,
    make_controller,
    options_from_text,
)
from workbench.sim.runner import control_context, nominal_model, run
from workbench.sim.scenario import builtin_scenario
from workbench.sim.streams import streams

N_PAIRS = 240
REFERENCE = ("qpsolvers", "quadprog")  # an exact active-set solver, independent of casadi
PAIRS = [p for p in all_backend_pairs() if p[0] != "numpy"]


def short(scenario, duration: float):
    """The scenario cut to `duration` s (steady-state window moved inside it)."""
    return replace(
        scenario, duration=duration, steady_start=min(scenario.steady_start, duration / 2)
    )


def nominal() -> AxisModel:
    sc = builtin_scenario("paper-case1-mpc")
    return AxisModel.from_nominal(nominal_model(sc))


def condensed(limit: float = 300.0, **opts):
    return build_condensed(Options(**opts), nominal(), np.eye(3), limit)


def random_problems(mpc, rng: np.random.Generator, n: int) -> list[dict]:
    """Random (state, reference) pairs; a third each with small, medium and large errors, so
    that a good share drives the input to its limit somewhere in the horizon."""
    out = []
    for i in range(n):
        err_scale = (0.02, 0.3, 3.0)[i % 3]
        x0 = np.concatenate([rng.uniform(-5, 5, 3), rng.uniform(-1, 1, 3)])
        tau_prev = rng.uniform(-300, 300, 3)
        eta_r = x0[:3] + rng.normal(0.0, err_scale, 3)
        v_r = rng.uniform(-0.5, 0.5, 3)
        a_r = rng.uniform(-0.1, 0.1, 3)
        data = mpc.G @ mpc.zvec(x0, tau_prev, eta_r, v_r, a_r)
        out.append(dict(x0=x0, tau_prev=tau_prev, eta_r=eta_r, v_r=v_r, a_r=a_r, data=data))
    return out


@pytest.fixture(scope="module")
def qp_set():
    mpc = condensed()
    problems = random_problems(mpc, np.random.default_rng(20240604), N_PAIRS)
    ref = make_backend(*REFERENCE)
    n = mpc.n
    ref.setup(mpc.P, mpc.A, np.zeros(n), np.zeros(n))
    sols = []
    for p in problems:
        d = p["data"]
        w, ok, _ = ref.solve(d[:n], d[n : 2 * n], d[2 * n :])
        assert ok
        sols.append(w.copy())
    return mpc, problems, np.array(sols)


def first_moves(mpc, problems, ws) -> np.ndarray:
    return np.array([p["tau_prev"] + mpc.scale * w[:3] for p, w in zip(problems, ws, strict=True)])


def active_mask(mpc, problems, ws, tol: float = 1e-9) -> np.ndarray:
    n = mpc.n
    out = []
    for p, w in zip(problems, ws, strict=True):
        aw, d = mpc.A @ w, p["data"]
        out.append(bool(np.any(aw - d[n : 2 * n] < tol) or np.any(d[2 * n :] - aw < tol)))
    return np.array(out)


# --- (1) every backend, same first move --------------------------------------------------------


def test_qp_data_matches_the_written_out_formulas(qp_set):
    mpc, problems, _ = qp_set
    for p in problems[:20]:
        q, lo, hi = mpc.qp_vectors(p["x0"], p["tau_prev"], p["eta_r"], p["v_r"], p["a_r"])
        np.testing.assert_allclose(p["data"], np.concatenate([q, lo, hi]), rtol=1e-12, atol=1e-9)


def test_a_good_share_of_the_random_problems_has_active_constraints(qp_set):
    mpc, problems, ws = qp_set
    active = active_mask(mpc, problems, ws)
    share = active.mean()
    # measured 0.65 (155 of 240) for this seed: the large- and medium-error thirds mostly
    assert 0.25 <= share <= 0.75, share
    assert len(problems) >= 200


@pytest.mark.parametrize("pair", PAIRS, ids=lambda p: f"{p[0]}-{p[1]}")
def test_backend_gives_the_same_first_move(qp_set, pair):
    mpc, problems, ref_ws = qp_set
    backend = make_backend(*pair)
    n = mpc.n
    backend.setup(mpc.P, mpc.A, np.zeros(n), np.zeros(n))
    ws = []
    for p in problems:
        d = p["data"]
        w, ok, _ = backend.solve(d[:n], d[n : 2 * n], d[2 * n :])
        assert ok, pair
        ws.append(w.copy())
    ws = np.array(ws)
    tau, tau_ref = first_moves(mpc, problems, ws), first_moves(mpc, problems, ref_ws)
    err = np.abs(tau - tau_ref)
    allowed = np.maximum(1e-3, 1e-4 * np.abs(tau_ref))
    assert np.all(err <= allowed), (pair, float(err.max()))
    if pair in EXACT:  # active-set methods: the same vertex, to round-off
        assert float(err.max()) <= 1e-9, (pair, float(err.max()))
        assert float(np.abs(ws - ref_ws).max()) <= 1e-9


def test_numpy_backend_reports_success_exactly_when_no_constraint_binds(qp_set):
    mpc, problems, ref_ws = qp_set
    backend = make_backend("numpy")
    n = mpc.n
    backend.setup(mpc.P, mpc.A, np.zeros(n), np.zeros(n))
    active = active_mask(mpc, problems, ref_ws, tol=1e-7)
    for p, w_ref, act in zip(problems, ref_ws, active, strict=True):
        d = p["data"]
        w, ok, _ = backend.solve(d[:n], d[n : 2 * n], d[2 * n :])
        if ok:
            assert np.abs(w - w_ref).max() <= 1e-9
        else:
            assert act


# --- (4) unconstrained: the QP is the closed-form least-squares move ---------------------------


def test_unconstrained_qp_equals_least_squares(qp_set):
    """With the limit out of reach, argmin ||Qc^.5 (f + Theta dU)||^2 + ||Rc^.5 dU||^2 in N,
    solved by lstsq on the stacked system (never touching P, q, the scaling or the norm)."""
    big = condensed(limit=1e7)
    rng = np.random.default_rng(7)
    problems = random_problems(big, rng, 30)
    n = big.n
    for pair in (("casadi", "daqp"), ("osqp", "osqp"), ("numpy", "unconstrained")):
        backend = make_backend(*pair)
        backend.setup(big.P, big.A, np.zeros(n), np.zeros(n))
        for p in problems:
            d = p["data"]
            w, ok, _ = backend.solve(d[:n], d[n : 2 * n], d[2 * n :])
            assert ok
            f = big.free_error(p["x0"], p["tau_prev"], p["eta_r"], p["v_r"], p["a_r"])
            stacked = np.vstack([math.sqrt(big.qw) * big.Theta, math.sqrt(big.rw) * np.eye(n)])
            rhs = np.concatenate([-math.sqrt(big.qw) * f, np.zeros(n)])
            du_ls = np.linalg.lstsq(stacked, rhs, rcond=None)[0]
            tol = 1e-3 if pair[0] == "osqp" else 1e-6  # N; OSQP without active set: ADMM eps
            np.testing.assert_allclose(big.scale * w, du_ls, rtol=0, atol=tol)
            # and it is a minimum of the cost as written
            c0 = big.cost(du_ls, p["x0"], p["tau_prev"], p["eta_r"], p["v_r"], p["a_r"])
            c1 = big.cost(
                du_ls + rng.normal(0, 1.0, n),
                p["x0"],
                p["tau_prev"],
                p["eta_r"],
                p["v_r"],
                p["a_r"],
            )
            assert c0 <= c1


def test_condensed_prediction_equals_stepping_the_model():
    mpc = condensed()
    rng = np.random.default_rng(3)
    for _ in range(10):
        x0 = rng.normal(0, 1, 6)
        tau_prev = rng.uniform(-300, 300, 3)
        du = rng.normal(0, 50, mpc.n)
        stepped = mpc.predict(x0, tau_prev, du).ravel()
        condensed_y = mpc.Psi @ x0 + mpc.Gamma @ tau_prev + mpc.Cc + mpc.Theta @ du
        np.testing.assert_allclose(condensed_y, stepped, rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize("psi", [0.0, 0.4])
@pytest.mark.parametrize("h", [0.01, 0.2])
def test_zoh_discretisation_equals_the_matrix_exponential(psi, h):
    model = nominal()
    c, s = math.cos(psi), math.sin(psi)
    J = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    Ad, Bd, cd = discretise(model, J, h)
    # continuous [eta; v] with inputs [tau; 1] (the restoring force as a constant input)
    Ac = np.zeros((10, 10))
    Ac[:3, 3:6] = J
    Ac[3:6, 3:6] = -np.diag(model.drag / model.mass)
    Ac[3:6, 6:9] = np.diag(1.0 / model.mass)
    Ac[3:6, 9] = -model.restoring / model.mass
    E = scipy.linalg.expm(Ac * h)
    np.testing.assert_allclose(Ad, E[:6, :6], rtol=1e-11, atol=1e-14)
    np.testing.assert_allclose(Bd, E[:6, 6:9], rtol=1e-11, atol=1e-16)
    np.testing.assert_allclose(cd, E[:6, 9], rtol=1e-11, atol=1e-16)


def test_zoh_integrals_small_drag_branch_is_continuous():
    h = 0.2
    for a in (1e-9, 1e-5, 0.999e-3 / h, 1.001e-3 / h):
        phi, e1, e2 = zoh_integrals(np.array([a]), h)
        ex = scipy.linalg.expm(np.array([[-a, 1.0, 0.0], [0.0, 0.0, 1.0], [0.0, 0.0, 0.0]]) * h)
        np.testing.assert_allclose([phi[0], e1[0], e2[0]], [ex[0, 0], ex[0, 1], ex[0, 2]], 1e-12)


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
