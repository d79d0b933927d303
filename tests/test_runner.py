"""The closed loop: zero-order hold, common random numbers, determinism, failures, traces."""

from __future__ import annotations

import numpy as np
import pytest

import workbench.sim.runner as runner_module
import workbench.sim.step_core as step_core
from controllers.base import ControlContext, Observation
from workbench.sim.model import Plant
from workbench.sim.runner import run
from workbench.sim.scenario import builtin_scenario
from workbench.sim.trace import Trace


class Wobble:
    """A deterministic open-loop command that changes every step (to see the hold)."""

    name = "wobble"

    def reset(self, ctx: ControlContext) -> None:
        self.T = ctx.T

    def step(self, obs: Observation) -> np.ndarray:
        return np.array([50 * np.sin(obs.k), 30 * np.cos(0.5 * obs.k), 20.0 + obs.k % 3])


class Constant:
    name = "constant"

    def reset(self, ctx):
        return None

    def step(self, obs):
        return np.array([10.0, -5.0, 5.0])


@pytest.mark.parametrize("T", [0.01, 0.02, 0.05, 0.1])
def test_zero_order_hold(monkeypatch, T):
    calls = []

    def recording_advance(settings, plant, cmd, *rest):  # the world's step between two calls
        calls.append((np.array(cmd, float), settings.substeps))
        return step_core.advance(settings, plant, cmd, *rest)

    monkeypatch.setattr(runner_module, "advance", recording_advance)
    monkeypatch.setattr(runner_module, "compiled_world", lambda *a: None)  # the one recorded
    scenario = builtin_scenario("paper-case1").with_(T=T, duration=2.0, steady_start=1.0)
    trace = run(scenario, Wobble(), seed=1)
    n = scenario.n_steps
    (_, at_start), *calls = calls  # t_0: a step of no length from rest
    assert at_start == 0 and len(calls) == n
    assert all(sub == round(T / 0.01) for _, sub in calls)
    np.testing.assert_array_equal(np.array([tau for tau, _ in calls]), trace.tau)
    # independent check: integrate the plant dt by dt with the command held over each period
    plant = Plant(scenario.vehicle)
    for k in range(n):
        for _ in range(int(round(T / 0.01))):
            plant.advance(trace.tau[k], 1)
        np.testing.assert_allclose(plant.eta, trace.eta[k + 1], rtol=0, atol=1e-12)


@pytest.mark.parametrize(
    "case, changes",
    [
        ("paper-case1", {}),
        ("paper-case2", {"process_noise": "velocity", "tau_max": 60.0}),
        ("paper-case3", {"process_noise": "force", "T": 0.05}),
        ("paper-case1", {"position": "one_step", "position_sigma": 0.1, "divergence_bound": 0.3}),
    ],
)
def test_the_compiled_world_step_is_the_interpreted_one_bit_for_bit(monkeypatch, case, changes):
    """Where numba is loaded the runner steps the world compiled (workbench.sim.serial_kernel);
    every logged number is the interpreted step's, to the last bit, and so is a divergence."""
    import numba  # noqa: F401 - loaded, as a compiled controller loads it

    from controllers.enkf_tde import EnKFTDEController

    scenario = builtin_scenario(case).with_(duration=3.0, steady_start=1.0, **changes)
    for make in (EnKFTDEController, Wobble):
        compiled = run(scenario, make(), seed=4)
        with monkeypatch.context() as m:
            m.setattr(runner_module, "compiled_world", lambda *a: None)
            interpreted = run(scenario, make(), seed=4)
        assert (compiled.status, compiled.fail_step) == (interpreted.status, interpreted.fail_step)
        for name in ("eta", "nu", "tau", "z", "eta_hat", "v_hat"):
            a, b = getattr(compiled, name), getattr(interpreted, name)
            assert a.shape == b.shape and np.array_equal(a, b, equal_nan=True), name


def test_same_seed_same_trace_bit_for_bit():
    scenario = builtin_scenario("paper-case2").with_(
        duration=5.0, steady_start=2.0, process_noise="velocity"
    )
    from controllers.enkf_tde import EnKFTDEController

    a = run(scenario, EnKFTDEController(), seed=11)
    b = run(scenario, EnKFTDEController(), seed=11)
    c = run(scenario, EnKFTDEController(), seed=12)
    for name in ("eta", "nu", "tau", "z", "eta_hat", "v_hat"):
        assert np.array_equal(getattr(a, name), getattr(b, name), equal_nan=True), name
    assert not np.array_equal(a.z, c.z)


def test_two_controllers_see_the_same_noise():
    scenario = builtin_scenario("paper-case3").with_(
        duration=5.0, steady_start=2.0, process_noise="force"
    )
    a = run(scenario, Wobble(), seed=4)
    b = run(scenario, Constant(), seed=4)
    noise_a = a.z - a.nu[:-1]
    noise_b = b.z - b.nu[:-1]
    # z - v recovers the draw up to one rounding of the addition z = v + noise
    np.testing.assert_allclose(noise_a, noise_b, rtol=0, atol=1e-14)
    assert not np.allclose(a.nu, b.nu)
    # and the noise has the case's variances
    r = np.array(scenario.noise.r)
    long = run(scenario.with_(duration=100.0), Constant(), seed=4)
    np.testing.assert_allclose((long.z - long.nu[:-1]).var(axis=0), r, rtol=0.05)


def test_velocity_process_noise_has_variance_T_Q():
    scenario = builtin_scenario("paper-case2").with_(process_noise="velocity", duration=50.0)
    a = run(scenario, Constant(), seed=0)
    # v(k+1) = plant(v(k), tau(k)) + kick(k): the residual of a noise-free step is the kick
    expected = scenario.T * np.array(scenario.noise.q)
    measured = np.var(a.nu[1:] - _one_step_without_noise(scenario, a), axis=0)
    np.testing.assert_allclose(measured, expected, rtol=0.1)


def _one_step_without_noise(scenario, trace: Trace) -> np.ndarray:
    """v(k+1) predicted from v(k) by the noise-free plant under the same command."""
    out = []
    for k in range(trace.n_done):
        plant = Plant(scenario.vehicle)
        plant.reset(nu0=trace.nu[k])
        plant.advance(trace.tau[k], scenario.substeps)
        out.append(plant.nu)
    return np.array(out)


class Explodes:
    name = "explodes"

    def __init__(self, mode: str, at: int = 7):
        self.mode, self.at = mode, at

    def reset(self, ctx):
        return None

    def step(self, obs):
        if obs.k < self.at:
            return np.zeros(3)
        if self.mode == "raise":
            raise RuntimeError("boom")
        if self.mode == "nan":
            return np.array([np.nan, 0, 0])
        if self.mode == "shape":
            return np.zeros(4)
        return np.full(3, 1e9)  # drives the vehicle away: divergence


@pytest.mark.parametrize(
    ("mode", "status", "fragment"),
    [
        ("raise", "failed", "RuntimeError: boom"),
        ("nan", "failed", "non-finite"),
        ("shape", "failed", "shape (4,)"),
        ("push", "diverged", "beyond the bound"),
    ],
)
def test_misbehaving_controllers_are_recorded_not_raised(mode, status, fragment):
    trace = run(
        builtin_scenario("paper-case1").with_(duration=20.0, steady_start=20.0 / 2),
        Explodes(mode),
        seed=0,
    )
    assert trace.status == status
    assert fragment in trace.reason
    assert trace.fail_step is not None and trace.fail_step >= 7
    assert len(trace.tau) == trace.n_done and len(trace.eta) == trace.n_done + 1


def test_trace_round_trips_losslessly(tmp_path):
    from controllers.tdc import TDCController

    trace = run(
        builtin_scenario("paper-case1").with_(duration=3.0, steady_start=3.0 / 2),
        TDCController(),
        seed=2,
    )
    path = tmp_path / "t.npz"
    trace.save(path)
    back = Trace.load(path)
    for name in ("t", "eta", "nu", "eta_r", "v_r", "tau", "z", "compute_ns", "eta_hat", "v_hat"):
        a, b = getattr(trace, name), getattr(back, name)
        assert a.dtype == b.dtype and np.array_equal(a, b, equal_nan=True), name
    assert back.meta() == trace.meta()


def test_garbage_collector_is_restored_after_a_run():
    import gc

    assert gc.isenabled()
    run(builtin_scenario("paper-case1").with_(duration=2.0, steady_start=1.0), Explodes("raise"))
    assert gc.isenabled()
    gc.disable()
    try:
        run(builtin_scenario("paper-case1").with_(duration=2.0, steady_start=1.0), Constant())
        assert not gc.isenabled()  # a caller's choice is kept
    finally:
        gc.enable()


def test_streams_built_when_asked_for_draw_as_spawned_children():
    """Each stream is built on first use; its draws are those of child i of the seed's
    SeedSequence (the numbers every recorded run was made with), whatever the order of use."""
    from workbench.sim.streams import STREAMS, streams

    for seed in (0, 3, 2**40 + 1):
        children = np.random.SeedSequence(seed).spawn(len(STREAMS))
        lazy = streams(seed)
        assert list(lazy) == list(STREAMS) and len(lazy) == len(STREAMS)
        for name in reversed(STREAMS):  # another order than the spawn's
            want = np.random.Generator(np.random.PCG64(children[STREAMS.index(name)]))
            assert (lazy[name].standard_normal(7) == want.standard_normal(7)).all(), name
        assert lazy["process"] is lazy["process"]
    with pytest.raises(KeyError):
        streams(0)["nope"]
    a, b = streams(None), streams(None)
    assert a["process"].standard_normal() != b["process"].standard_normal()
