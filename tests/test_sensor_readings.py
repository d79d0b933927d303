"""The readings of what the controller is given, each against an independent computation:
position measured (the law's error uses the true position), the one-step position, the
position sensor's noise, eq. (46) read literally (the filter observes the true velocity), the
per-step process noise (the plant's velocity increments have variance Q); and the new reading
cells change no existing cell."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from controllers.base import ControlContext, DeadReckoning, Observation
from controllers.estimators import EnKFEstimator
from workbench.sim.batch import run_batch
from workbench.sim.registry import ControllerSpec, make_controller
from workbench.sim.runner import run
from workbench.sim.scenario import Scenario, builtin_scenario
from workbench.sim.streams import streams
from workbench.study.results import ResultStore

ROOT = Path(__file__).resolve().parents[1]
M_RB, T = 219.8, 0.01
KP, KD = np.array([19.0, 8.0, 3.0]), np.array([37.0, 15.0, 4.0])
LAWS = [
    ("tdc", {"estimator": "raw"}),
    ("linear", {"form": "pd"}),
    ("enkf_tde", {"estimator_options": {"n_ensemble": 20}}),
    ("mpc", {}),
]


def short(name: str = "paper-case1", **changes) -> Scenario:
    return builtin_scenario(name).with_(duration=3.0, steady_start=1.0, **changes)


def test_measured_position_is_the_true_one_and_the_tdc_command_follows_by_hand() -> None:
    sc = builtin_scenario("noise-free").with_(duration=2.0, steady_start=1.0, position="measured")
    tr = run(sc, make_controller(ControllerSpec("tdc", {"estimator": "raw"})), seed=0)
    assert tr.status == "ok"
    assert np.array_equal(tr.eta_hat, tr.eta[:-1])  # the law's position is the true eta(k)
    # eq. (15) acceleration reading + eq. (18), by hand from the true state (noise-free: z = v)
    ref = sc.reference.sample(tr.t)
    tau_prev, v_prev = np.zeros(3), np.zeros(3)
    for k in range(len(tr.tau)):
        v = tr.nu[k]
        e, e_dot = ref[0][k] - tr.eta[k], ref[1][k] - v
        u = v + T * (ref[2][k] + KP * e + KD * e_dot)
        tau = tau_prev + (M_RB / T) * (u - 2 * v + v_prev)
        assert tr.tau[k] == pytest.approx(tau, rel=1e-9, abs=1e-9), k
        tau_prev, v_prev = tau, v
    # dead reckoned, the same law integrates its velocity instead: a hand sum T * v_hat
    dr = run(sc.with_(position="dead_reckoned"), make_controller(ControllerSpec("tdc", {})), 0)
    hand = np.vstack([np.zeros(3), np.cumsum(T * dr.v_hat, axis=0)[:-1]])
    assert dr.eta_hat == pytest.approx(hand, abs=1e-12)


@pytest.mark.parametrize(("name", "opts"), LAWS)
def test_every_law_uses_the_one_step_position(name: str, opts: dict) -> None:
    sc = short("paper-case1-mpc" if name == "mpc" else "paper-case1", position="one_step")
    for impl in ("fast", "reference"):
        o = {**opts, "implementation": impl}
        tr = run(sc, make_controller(ControllerSpec(name, o)), seed=2)
        assert tr.status == "ok"
        assert np.array_equal(tr.eta_hat[0], tr.eta[0])
        # eta_hat(k) = eta(k-1) + T J v_hat(k-1), J = I (heading held at 0)
        hand = tr.eta[:-2] + T * tr.v_hat[:-1]
        assert tr.eta_hat[1:] == pytest.approx(hand, rel=1e-12, abs=1e-12), impl
        measured = run(sc.with_(position="measured"), make_controller(ControllerSpec(name, o)), 2)
        assert np.array_equal(measured.eta_hat, measured.eta[:-1])


def test_position_noise_has_its_sigma_and_moves_no_other_stream() -> None:
    sc = builtin_scenario("paper-case1").with_(duration=20.0, steady_start=1.0, position="measured")
    exact = run(sc, make_controller(ControllerSpec("tdc", {"estimator": "raw"})), seed=5)
    noisy_sc = sc.with_(position_sigma=0.05)
    noisy = run(noisy_sc, make_controller(ControllerSpec("tdc", {"estimator": "raw"})), seed=5)
    err = noisy.eta_hat - noisy.eta[:-1]
    n = len(err)
    assert np.abs(err.mean(axis=0)).max() < 4 * 0.05 / np.sqrt(n)
    assert err.std(axis=0, ddof=1) == pytest.approx([0.05] * 3, rel=4 * np.sqrt(2 / n))
    # the fix's own stream: the sensor noise of the velocity is the same realisation
    assert noisy.z - noisy.nu[:-1] == pytest.approx(exact.z - exact.nu[:-1], abs=1e-12)
    draws = streams(5)["position"].standard_normal((sc.n_steps, 3)) * 0.05
    assert err == pytest.approx(draws[:n], abs=1e-12)


def test_default_scenarios_keep_their_digests() -> None:
    """Fields added for the readings are left out at their defaults: every scenario of the
    committed report keeps its digest, so its runs keep their ids."""
    manifest = ResultStore(ROOT / "reports").read_manifest()
    digests = {s["digest"] for s in manifest["scenarios"]}
    for name in ("paper-case1", "paper-case2", "paper-case3", "paper-case1-mpc", "noise-free"):
        assert builtin_scenario(name).digest() in digests, name
    for mode in ("velocity", "force"):
        assert builtin_scenario("paper-case2").with_(process_noise=mode).digest() in digests
    sc = builtin_scenario("paper-case1")
    changed = {
        sc.with_(position="measured").digest(),
        sc.with_(position="one_step").digest(),
        sc.with_(measurement="true").digest(),
        sc.with_(process_noise="per_step").digest(),
    }
    assert len(changed) == 4 and sc.digest() not in changed


def test_eq46_literal_feeds_the_true_velocity_and_the_filter_perturbs_it() -> None:
    sc = short(measurement="true")
    spec = ControllerSpec("enkf_tde", {"estimator_options": {"n_ensemble": 30}})
    tr = run(sc, make_controller(spec), seed=1)
    assert np.array_equal(tr.z, tr.nu[:-1])  # the controller's z(k) is the real v(k)
    noisy = run(sc.with_(measurement="noisy"), make_controller(spec), seed=1)
    assert not np.array_equal(noisy.z, noisy.nu[:-1])
    (batched,) = run_batch(sc, lambda: make_controller(spec), [1])  # batched: the same run
    assert batched.batched and batched.eta == pytest.approx(tr.eta, rel=1e-9, abs=1e-9)
    # eqs. (44)-(47) by hand on one step with z = v: members u + sqrt(Q) xi, observations
    # v + sqrt(R) zeta, K = P (P + R)^-1, the mean of the analysed members
    q, r = np.array([0.16, 0.04, 0.09]), np.array([0.64, 0.04, 1.0])
    ctx = ControlContext(
        T, M_RB, KP, KD, q, r, np.full(3, np.inf), 0.0, 10, np.random.default_rng(7)
    )
    est = EnKFEstimator(n_ensemble=40, implementation="reference")
    est.reset(ctx)
    est.update(np.zeros(3), np.zeros(3))  # k = 0: v_hat(0) = 0
    v_true, u = np.array([0.3, -0.1, 0.2]), np.array([0.25, -0.05, 0.1])
    rng = np.random.default_rng(7)
    members = u + rng.standard_normal((40, 3)) * np.sqrt(q)
    dev = members - members.mean(axis=0)
    p = dev.T @ dev / 39
    obs = v_true + rng.standard_normal((40, 3)) * np.sqrt(r)
    gain = p @ np.linalg.inv(p + np.diag(r))
    hand = (members + (obs - members) @ gain.T).mean(axis=0)
    assert est.update(v_true, u) == pytest.approx(hand, rel=1e-12)


class ZeroForce:
    """A controller that commands nothing (so the plant's velocity moves only by the noise)."""

    name = "zero"

    def reset(self, ctx) -> None:
        return None

    def step(self, obs: Observation) -> np.ndarray:
        return np.zeros(3)


@pytest.mark.parametrize(("mode", "factor"), [("per_step", 1.0), ("velocity", T)])
def test_per_step_process_noise_has_variance_q_per_step(mode: str, factor: float) -> None:
    q = np.array([0.16, 0.04, 0.09])
    sc = builtin_scenario("paper-case1").with_(
        duration=50.0,
        process_noise=mode,
        drag_scale=0.0,
        buoyancy_scale=0.0,
        divergence_bound=1e9,  # a velocity random walk without drag goes far
    )
    tr = run(sc, ZeroForce(), seed=4)
    assert tr.status == "ok"
    kicks = np.diff(tr.nu, axis=0)  # no drag, no buoyancy, no command: the noise alone
    n = len(kicks)
    assert kicks.var(axis=0, ddof=1) == pytest.approx(q * factor, rel=5 * np.sqrt(2 / n))
    draws = streams(4)["process"].standard_normal((sc.n_steps, 3)) * np.sqrt(q * factor)
    assert kicks == pytest.approx(draws, rel=1e-9, abs=1e-12)


def test_per_step_noise_runs_batched_as_per_seed() -> None:
    sc = short(process_noise="per_step")
    spec = ControllerSpec("tdc", {"estimator": "raw"})
    batched = run_batch(sc, lambda: make_controller(spec), [0, 3])
    for seed, b in zip([0, 3], batched, strict=True):
        a = run(sc, make_controller(spec), seed=seed)
        assert b.batched and a.eta == pytest.approx(b.eta, rel=1e-9, abs=1e-9)


def test_dead_reckoning_helper_corrects_with_a_fix() -> None:
    ctx = ControlContext(T, M_RB, KP, KD, np.ones(3), np.ones(3), np.full(3, np.inf), 0.0, 3, None)
    dr = DeadReckoning()
    dr.reset(ctx)
    zero = np.zeros(3)
    obs = Observation(0, 0.0, zero, zero, zero, zero, zero, zero, zero)
    assert np.array_equal(dr.correct(obs), zero)  # no fix: dead reckoning
    dr.advance(np.array([1.0, 2.0, 3.0]))
    fix = np.array([5.0, 6.0, 7.0])
    assert dr.correct(obs._replace(eta_fix=fix)) == pytest.approx(fix)
    assert dr.correct(obs._replace(eta_fix=fix, eta_fix_age=1)) == pytest.approx(
        fix + T * np.array([1.0, 2.0, 3.0])
    )


def test_new_reading_cells_change_no_existing_cell() -> None:
    """Every experiment of the committed report keeps its cells' scenarios; the new readings
    add experiments whose dead-reckoned cells are the tables' own runs."""
    from workbench.study.catalog import paper_study
    from workbench.study.experiments import Plan

    study = paper_study(Plan())
    exps = {e.name: e for e in study.experiments}
    manifest = ResultStore(ROOT / "reports").read_manifest()
    for old in manifest["experiments"]:
        if old["name"] not in exps:
            continue
        new = exps[old["name"]]
        old_digests = [c["scenario_digest"] for c in old["cells"]]
        assert [c.scenario.digest() for c in new.cells][: len(old_digests)] == old_digests
    table5 = {(c.scenario.digest(), c.spec.key()) for c in exps["table5"].cells}
    position = exps["reading_position"].cells
    dead = [c for c in position if c.scenario.position == "dead_reckoned"]
    assert dead and {(c.scenario.digest(), c.spec.key()) for c in dead} <= table5
    assert {c.scenario.position for c in position} == {"dead_reckoned", "measured", "one_step"}
    assert all(c.seeds == tuple(range(20)) for c in position)
    assert {c.scenario.measurement for c in exps["reading_eq46"].cells} == {"true"}


@pytest.mark.parametrize("position", ["measured", "one_step"])
@pytest.mark.parametrize(("name", "opts"), LAWS[:3])
def test_position_readings_run_batched_as_per_seed(position: str, name: str, opts: dict) -> None:
    sc = short(position=position, position_sigma=0.02)
    spec = ControllerSpec(name, opts)
    batched = run_batch(sc, lambda: make_controller(spec), [0, 6])
    for seed, b in zip([0, 6], batched, strict=True):
        a = run(sc, make_controller(spec), seed=seed)
        assert b.batched
        for field in ("eta", "tau", "eta_hat", "v_hat"):
            assert getattr(b, field) == pytest.approx(getattr(a, field), rel=1e-9, abs=1e-9)
