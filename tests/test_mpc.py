"""The predictive controller's QP: every backend gives the same first move, and the condensed
QP equals independent ground truth (stepped model, expm, least squares). The closed loop
(input limit, tracking, options) is tests/test_mpc_closed_loop.py."""

from __future__ import annotations

import math

import numpy as np
import pytest
import scipy.linalg

from controllers.mpc import Options
from controllers.mpc_condense import AxisModel, build_condensed, discretise, zoh_integrals
from controllers.qp_backends import EXACT, all_backend_pairs, make_backend
from workbench.sim.runner import nominal_model
from workbench.sim.scenario import builtin_scenario

N_PAIRS = 240
REFERENCE = ("qpsolvers", "quadprog")  # an exact active-set solver, independent of casadi
PAIRS = [p for p in all_backend_pairs() if p[0] != "numpy"]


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
