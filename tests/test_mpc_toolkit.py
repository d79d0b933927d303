"""The public MPC toolkit: condensing with per-axis weights, a blocking matrix, a terminal
weight and extra inputs equals stepping the model; the example plug-in built only from it passes
check-controller, runs in a study, and its recorded QPs equal an independent box-QP solution."""

from __future__ import annotations

import ast
import re
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from scipy.optimize import lsq_linear

from controllers.mpc_toolkit import (
    EXACT,
    AxisModel,
    condense,
    dare_terminal_weight,
    discretise,
    hold_blocking,
)
from tests.helpers import ROOT
from workbench.cli.main import main
from workbench.sim.registry import ControllerSpec, controller_entries, make_controller
from workbench.sim.runner import nominal_model, run
from workbench.sim.scenario import builtin_scenario
from workbench.study.results import ResultStore

EXAMPLE = ROOT / "examples" / "terminal_cost_mpc.py"
SPEC = f"{EXAMPLE}:TerminalCostMPC"
TS, NP, NC = 0.2, 6, 3


def model() -> AxisModel:
    return AxisModel.from_nominal(nominal_model(builtin_scenario("paper-case1-mpc")))


def rotation(psi: float) -> np.ndarray:
    c, s = np.cos(psi), np.sin(psi)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def general_qp(psi: float = 0.3):
    """Every feature at once: per-axis weights, a non-hold blocking, a terminal weight, a
    disturbance input d (a force, entering like tau) and a held heading."""
    J = rotation(psi)
    Ad, Bd, cd = discretise(model(), J, TS)
    blocking = np.zeros((NP, NC))
    blocking[0:2, 0] = 1.0
    blocking[2:, 0:2] = 1.0
    blocking[4:, 2] = 0.5  # a move that acts at half strength at the end: any matrix is allowed
    qw, rw = np.array([0.1, 0.2, 0.05]), np.array([1e-5, 2e-5, 5e-6])
    S = dare_terminal_weight(model(), J, TS, qw, rw)
    qp = condense(
        Ad, Bd, cd, TS, NP, NC, qw, rw, 300.0, "taylor",
        blocking=blocking, terminal=S, extra_inputs={"d": Bd}, J=J,
    )  # fmt: skip
    return qp, (Ad, Bd, cd, J, qw, rw, S, blocking)


def stepped_cost(parts, x0, tau_prev, d, r, dU) -> float:
    """The objective written out: step the model, weigh each error (no condensed matrix)."""
    Ad, Bd, cd, J, qw, rw, S, blocking = parts
    eta_r, v_r, a_r = r
    moves = dU.reshape(NC, 3)
    x, cost = np.array(x0, float), 0.0
    for j in range(NP):
        tau = tau_prev + blocking[j] @ moves
        x = Ad @ x + Bd @ tau + cd + Bd @ d
        t = (j + 1) * TS
        e = x[:3] - (eta_r + t * v_r + 0.5 * t * t * a_r)
        cost += float(e @ (qw * e))
    t = NP * TS
    e_n = x - np.concatenate([eta_r + t * v_r + 0.5 * t * t * a_r, J.T @ (v_r + t * a_r)])
    return cost + float(dU @ (np.tile(rw, NC) * dU)) + float(e_n @ S @ e_n)


def test_the_condensed_qp_equals_stepping_the_model_with_every_feature():
    qp, parts = general_qp()
    rng = np.random.default_rng(4)
    for _ in range(20):
        x0 = rng.normal(0, 1, 6)
        tau_prev, d = rng.uniform(-300, 300, 3), rng.normal(0, 20, 3)
        r = tuple(rng.normal(0, 1, 3) for _ in range(3))
        z = qp.layout.vector(
            eta=x0[:3], v=x0[3:], tau_prev=tau_prev, eta_r=r[0], v_r=r[1], a_r=r[2], d=d
        )
        data = qp.G @ z
        q = data[: qp.n]
        dU = rng.normal(0, 50, qp.n)
        w = dU / qp.scale
        objective = qp.norm * (0.5 * w @ qp.P @ w + q @ w)
        want = stepped_cost(parts, x0, tau_prev, d, r, dU) - stepped_cost(
            parts, x0, tau_prev, d, r, np.zeros(qp.n)
        )
        assert objective == pytest.approx(want, rel=1e-9, abs=1e-9)
        # l <= A w <= u says -300 <= tau <= 300 for each distinct input tau_prev + B dU
        limited = np.tile(tau_prev, qp.m // 3) + qp.scale * (qp.A @ w)
        inputs = tau_prev + parts[-1] @ dU.reshape(NC, 3)
        assert qp.m // 3 == np.unique(parts[-1], axis=0).shape[0] == 3
        for row in limited.reshape(-1, 3):
            assert np.min(np.max(np.abs(inputs - row), axis=1)) <= 1e-9
        lo, hi = data[qp.n : qp.n + qp.m], data[qp.n + qp.m :]
        np.testing.assert_allclose(qp.scale * (qp.A @ w - lo), limited + 300.0, atol=1e-9)
        np.testing.assert_allclose(qp.scale * (hi - qp.A @ w), 300.0 - limited, atol=1e-9)


def test_an_extra_input_has_its_named_slice_and_no_magic_column():
    qp, parts = general_qp()
    at = qp.layout.slice
    assert (at("tau_prev"), at("one"), at("d")) == (slice(6, 9), slice(18, 19), slice(19, 22))
    # d enters the model as Bd d: the same predictions as a tau_prev larger by d
    rng = np.random.default_rng(1)
    x0, tau, d = rng.normal(0, 1, 6), rng.uniform(-100, 100, 3), rng.normal(0, 10, 3)
    r = {"eta_r": np.ones(3), "v_r": np.zeros(3), "a_r": np.zeros(3)}
    z1 = qp.layout.vector(eta=x0[:3], v=x0[3:], tau_prev=tau, d=d, **r)
    z2 = qp.layout.vector(eta=x0[:3], v=x0[3:], tau_prev=tau + d, d=np.zeros(3), **r)
    np.testing.assert_allclose((qp.G @ z1)[: qp.n], (qp.G @ z2)[: qp.n], rtol=1e-10, atol=1e-10)
    with pytest.raises(KeyError, match="no input 'dist'"):
        at("dist")


def test_hold_blocking_given_explicitly_is_the_default_bit_for_bit():
    Ad, Bd, cd = discretise(model(), np.eye(3), TS)
    a = condense(Ad, Bd, cd, TS, 10, 4, 0.1, 1.0 / 300**2, 300.0)
    b = condense(Ad, Bd, cd, TS, 10, 4, 0.1, 1.0 / 300**2, 300.0, blocking=hold_blocking(10, 4))
    for name in ("P", "A", "G", "Theta"):
        assert np.array_equal(getattr(a, name), getattr(b, name)), name


def test_the_riccati_terminal_weight_solves_the_riccati_equation():
    J = rotation(0.2)
    Ad, Bd, _ = discretise(model(), J, TS)
    qw, rw = 0.1, 1e-5
    S = dare_terminal_weight(model(), J, TS, qw, rw)
    Q = np.diag([qw] * 3 + [0.0] * 3)
    gain = np.linalg.solve(rw * np.eye(3) + Bd.T @ S @ Bd, Bd.T @ S @ Ad)
    residual = Ad.T @ S @ Ad - S - Ad.T @ S @ Bd @ gain + Q
    assert np.max(np.abs(residual)) <= 1e-9 * np.max(np.abs(S))
    assert np.all(np.linalg.eigvalsh(S) > -1e-12)


# --- the example plug-in --------------------------------------------------------------------------


def test_the_example_imports_only_the_public_api():
    tree = ast.parse(EXAMPLE.read_text())
    modules = {n.module for n in ast.walk(tree) if isinstance(n, ast.ImportFrom) and n.module} | {
        a.name for n in ast.walk(tree) if isinstance(n, ast.Import) for a in n.names
    }
    ours = {m for m in modules if m.split(".")[0] in ("controllers", "workbench")}
    assert ours == {"controllers.api"}


def test_the_docs_toolkit_table_is_the_public_toolkit():
    """docs/mpc.md's table names every toolkit name, and each is importable from the one public
    module of a plug-in."""
    import controllers.api as api
    import controllers.mpc_toolkit as toolkit

    part = (ROOT / "docs" / "mpc.md").read_text().split("## The toolkit", 1)[1]
    rows = [line for line in part.split("\n\n**", 1)[0].splitlines() if line.startswith("|")]
    listed = {n for row in rows[2:] for n in re.findall(r"`([A-Za-z_]\w*)", row.split("|")[1])}
    named = {n for row in rows[2:] for n in re.findall(r"`([A-Za-z_]\w*)", row)}
    assert listed and listed <= set(api.__all__), listed - set(api.__all__)
    assert set(toolkit.__all__) <= named, set(toolkit.__all__) - named
    assert all(getattr(api, n) is getattr(toolkit, n) for n in toolkit.__all__)


@pytest.mark.serial  # check-controller's step-time check bounds wall-clock percentiles by T
def test_the_example_passes_check_controller(capsys):
    rc = main(["check-controller", SPEC])
    lines = capsys.readouterr().out.strip().splitlines()
    assert rc == 0, lines


def test_the_example_runs_in_a_study_beside_the_builtin_mpc(tmp_path: Path):
    study = tmp_path / "s.toml"
    study.write_text(
        f"""
title = "terminal cost"
seeds = 2
[[scenario]]
label = "case 1"
base = "paper-case1"
duration = 4.0
steady_start = 2.0
[[controller]]
label = "MPC"
name = "mpc"
[[controller]]
label = "terminal"
name = "{SPEC}"
"""
    )
    out = tmp_path / "out"
    assert main(["study", str(study), "--out", str(out), "--jobs", "1", "--no-timing"]) == 0
    manifest = ResultStore(out).read_manifest()
    labels = {r["controller"] for r in manifest["actuator_limits"]}
    assert labels == {"MPC", "terminal"}
    runs = (out / "data" / "runs.csv").read_text()
    assert runs.count("terminal_cost_mpc") >= 2


def box_qp_solution(rec) -> np.ndarray:
    """min 0.5 w'Pw + q'w s.t. l <= A w <= u, solved independently: A is invertible (each row
    one distinct input), so y = A w turns it into a box QP, a bounded least-squares problem:
    with A^-T P A^-1 = L L', minimise ||L' y + L^-1 A^-T q||^2 over l <= y <= u."""
    Ainv = np.linalg.inv(rec.A)
    H = Ainv.T @ rec.P @ Ainv
    L = np.linalg.cholesky(0.5 * (H + H.T))
    d = -np.linalg.solve(L, Ainv.T @ rec.q)
    y = lsq_linear(L.T, d, bounds=(rec.l, rec.u), method="bvls", tol=1e-14).x
    return Ainv @ y


@pytest.mark.parametrize("pair", sorted(EXACT), ids=["-".join(p) for p in sorted(EXACT)])
def test_recorded_qps_equal_an_independent_box_qp_solution(pair):
    backend, solver = pair
    entries = controller_entries([SPEC])
    name = next(n for n, e in entries.items() if str(EXAMPLE) in e.source)
    ctrl = make_controller(ControllerSpec(name, {"backend": backend, "solver": solver}), entries)
    records = []
    ctrl.add_qp_hook(records.append)
    sc = replace(builtin_scenario("paper-case1-mpc"), duration=6.0, steady_start=3.0)
    assert run(sc, ctrl, seed=1).status == "ok"
    assert len(records) == 30 and all(r.ok for r in records)
    active = 0
    for rec in records:
        want = box_qp_solution(rec)
        np.testing.assert_allclose(rec.w, want, rtol=0, atol=1e-9)
        ax = rec.A @ want
        active += bool(np.any(np.isclose(ax, rec.l, atol=1e-9) | np.isclose(ax, rec.u, atol=1e-9)))
    assert active >= 3  # the heave step drives the limit: the constraints are tested too


def test_warm_start_changes_no_answer_of_an_exact_solver():
    entries = controller_entries([SPEC])
    name = next(n for n, e in entries.items() if str(EXAMPLE) in e.source)
    sc = replace(builtin_scenario("paper-case1-mpc"), duration=4.0, steady_start=2.0)
    plain = run(sc, make_controller(ControllerSpec(name), entries), seed=1)
    warm_ctrl = make_controller(ControllerSpec(name), entries)
    warm_ctrl.warm_start = True
    warm = run(sc, warm_ctrl, seed=1)
    np.testing.assert_allclose(warm.tau, plain.tau, rtol=0, atol=1e-9)
