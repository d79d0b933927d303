"""The batched loop against the serial one: every seed's trace, to 1e-9, whatever its batch."""

from __future__ import annotations

import math

import numpy as np
import pytest

from controllers.base import ControlContext, Observation, ObservationBatch
from controllers.linear import LinearController
from controllers.tdc import TDCController
from tests.helpers.batch_cases import drifting, short
from workbench.sim.batch import run_batch, supports_batch
from workbench.sim.metrics import run_metrics
from workbench.sim.registry import ControllerSpec, make_controller
from workbench.sim.runner import run
from workbench.sim.scenario import builtin_scenario
from workbench.sim.trace import Trace

ARRAYS = ("eta", "nu", "tau", "z", "eta_hat", "v_hat", "eta_r", "v_r", "t")
CASES = ("paper-case1", "paper-case2", "paper-case3", "noise-free")
LAWS = [
    ("tdc", {}),
    ("kf_tde", {}),
    ("enkf_tde", {}),
    ("enkf_tde", {"estimator_options": {"n_ensemble": 20}, "implementation": "drawn_statistics"}),
    ("enkf_tde", {"implementation": "reference", "estimator_options": {"n_ensemble": 10}}),
    ("linear", {}),
    ("linear", {"form": "mrb", "estimator": "kf"}),
    ("linear", {"estimator": "enkf", "estimator_options": {"n_ensemble": 10}}),
    ("tdc", {"estimator": "enkf_classic", "estimator_options": {"n_ensemble": 20}}),
    ("linear", {"estimator": "enkf_classic", "estimator_options": {"n_ensemble": 10}}),
]


def factory(name: str, options: dict):
    spec = ControllerSpec(name, options)
    return lambda: make_controller(spec)


def assert_same_run(batched: Trace, serial: Trace, atol: float = 1e-9) -> None:
    """Same status, same stop, same arrays (to atol) and the same labels."""
    assert batched.batched and not serial.batched
    for key in ("status", "reason", "fail_step", "fail_time", "seed", "controller"):
        assert getattr(batched, key) == getattr(serial, key), key
    assert batched.controller_options == serial.controller_options
    assert batched.scenario_digest == serial.scenario_digest
    for name in ARRAYS:
        a, b = getattr(batched, name), getattr(serial, name)
        assert a.shape == b.shape, name
        np.testing.assert_allclose(a, b, rtol=0, atol=atol, err_msg=name)


@pytest.mark.parametrize("case", CASES)
@pytest.mark.parametrize(("law", "options"), LAWS, ids=lambda x: str(x))
def test_batched_equals_serial(case, law, options):
    scenario = short(case)
    make = factory(law, options)
    seeds = [0, 1, 2, 7]
    batched = run_batch(scenario, make, seeds)
    for seed, tr in zip(seeds, batched, strict=True):
        assert_same_run(tr, run(scenario, make(), seed))


@pytest.mark.parametrize(
    "changes",
    [
        {"psi_c": 0.4, "tau_max": 150.0},
        {"process_noise": "force", "current": (0.1, -0.05, 0.0)},
        {"process_noise": "velocity", "current_sigma": 0.05, "current_tau": 5.0},
        {"T": 0.05},
        {"drag_scale": 2.0, "added_mass_scale": 0.5},
    ],
    ids=["heading-saturation", "force-current", "velocity-gauss-markov", "T=0.05", "mismatch"],
)
@pytest.mark.parametrize(
    ("law", "options"),
    [
        ("tdc", {}),
        ("enkf_tde", {"estimator_options": {"n_ensemble": 10, "forecast": "oracle"}}),
        ("linear", {}),
        ("tdc", {"estimator": "enkf_classic", "estimator_options": {"n_ensemble": 10}}),
    ],
    ids=str,
)
def test_batched_equals_serial_beyond_the_paper(changes, law, options):
    scenario = short("paper-case2", **changes)
    make = factory(law, options)
    seeds = [3, 4, 5]
    for seed, tr in zip(seeds, run_batch(scenario, make, seeds), strict=True):
        assert_same_run(tr, run(scenario, make(), seed))


@pytest.mark.parametrize("law", ["linear", "kf_tde"])
def test_seeds_that_diverge_mid_batch_end_like_their_serial_run(law):
    scenario = drifting(4.0 if law == "linear" else 0.3)
    make = factory(law, {})
    seeds = list(range(8))
    batched = run_batch(scenario, make, seeds)
    serial = [run(scenario, make(), s) for s in seeds]
    statuses = {tr.status for tr in serial}
    assert statuses == {"ok", "diverged"}, statuses  # the test needs both kinds
    steps = {tr.fail_step for tr in serial if tr.status == "diverged"}
    assert len(steps) > 1 and min(steps) > 50  # mid-run, at different steps
    for b, s in zip(batched, serial, strict=True):
        assert_same_run(b, s)


PLANT_LAWS = [  # with a divergence bound that some seeds of the batch leave and some do not
    ("tdc", {}, 0.3),
    ("kf_tde", {}, 0.4),
    ("enkf_tde", {"estimator_options": {"n_ensemble": 10}}, 0.5),
    ("linear", {}, 4.0),
    ("linear", {"estimator": "enkf_classic", "estimator_options": {"n_ensemble": 10}}, 4.0),
]


@pytest.mark.parametrize(("law", "options", "bound"), PLANT_LAWS, ids=str)
def test_one_batch_of_different_plants_equals_each_plants_serial_run(law, options, bound):
    """A sweep of the plant's scalings as one batch: every seed on its own plant, equal to its
    serial run, including seeds that diverge mid-batch while the others go on."""
    base = drifting(bound)
    plants = [
        base,
        base.with_(name="drag x2", drag_scale=2.0),
        base.with_(name="added mass x0.5", added_mass_scale=0.5),
        base.with_(name="buoyancy x1.5", buoyancy_scale=1.5),
    ]
    lanes = [(sc, seed) for seed in (0, 1, 2) for sc in plants]
    make = factory(law, options)
    batched = run_batch([sc for sc, _ in lanes], make, [seed for _, seed in lanes])
    statuses = set()
    for (sc, seed), tr in zip(lanes, batched, strict=True):
        serial = run(sc, make(), seed)
        assert tr.scenario == sc.name
        assert_same_run(tr, serial)
        statuses.add(serial.status)
    assert statuses == {"ok", "diverged"}, statuses  # the test needs both kinds


def test_a_batch_refuses_scenarios_that_differ_in_more_than_the_plant():
    from workbench.sim.batch import lane_key

    base = short("paper-case1")
    assert lane_key(base) == lane_key(base.with_(name="x", drag_scale=3.0))
    for other in (short("paper-case2"), base.with_(tau_max=150.0), base.with_(psi_c=0.3)):
        assert lane_key(other) != lane_key(base)
        with pytest.raises(ValueError, match="plant scalings"):
            run_batch([base, other], factory("tdc", {}), [0, 1])


class GlitchyTDC:
    """TDC that returns a NaN command at step 250 for seeds whose surge measurement is
    positive then (or raises, with `raises`): a seed-dependent failure mid-run, the same
    decision per seed in the serial and the batched loop."""

    name = "glitchy"
    raises = False

    def __init__(self) -> None:
        self.inner = TDCController()

    def reset(self, ctx: ControlContext) -> None:
        self.inner.reset(ctx)

    def step(self, obs: Observation) -> np.ndarray:
        tau = self.inner.step(obs)
        if obs.k == 250 and obs.z[0] > 0:
            if self.raises:
                raise RuntimeError("glitch")
            return np.array([math.nan, 0.0, 0.0])
        return tau

    def estimate(self):
        return self.inner.estimate()

    def reset_batch(self, ctxs) -> None:
        self.inner.reset_batch(ctxs)

    def step_batch(self, obs: ObservationBatch) -> np.ndarray:
        tau = self.inner.step_batch(obs).copy()
        hit = (obs.k == 250) & (obs.z[:, 0] > 0)
        if hit.any() and self.raises:
            raise RuntimeError("glitch")
        tau[hit] = [math.nan, 0.0, 0.0]
        return tau

    def estimate_batch(self):
        return self.inner.estimate_batch()


class RaisingTDC(GlitchyTDC):
    raises = True


@pytest.mark.parametrize("cls", [GlitchyTDC, RaisingTDC])
def test_seeds_that_fail_mid_batch_end_like_their_serial_run(cls):
    scenario = short("paper-case1")
    seeds = list(range(8))
    batched = run_batch(scenario, cls, seeds)
    serial = [run(scenario, cls(), s) for s in seeds]
    assert {tr.status for tr in serial} == {"ok", "failed"}
    assert {tr.fail_step for tr in serial if tr.status == "failed"} == {250}
    for b, s in zip(batched, serial, strict=True):
        if cls is RaisingTDC:  # the batch raised: its running seeds were re-run per seed
            assert not b.batched
            assert (b.status, b.reason, b.fail_step) == (s.status, s.reason, s.fail_step)
            np.testing.assert_array_equal(b.eta, s.eta)
        else:
            assert_same_run(b, s)


def test_a_seed_does_not_depend_on_its_batch():
    scenario = short("paper-case3")
    for law, options in [("tdc", {}), ("enkf_tde", {})]:
        make = factory(law, options)
        alone = run_batch(scenario, make, [5])[0]
        for seeds in ([5, 0, 1, 2], [9, 5], list(range(12))):
            other = run_batch(scenario, make, seeds)[seeds.index(5)]
            for name in ARRAYS:
                np.testing.assert_array_equal(getattr(other, name), getattr(alone, name))


def test_common_random_numbers_in_the_batch():
    """Two controllers on one seed see the same measurement noise z - nu, batched or not."""
    scenario = short("paper-case1")
    seeds = [0, 1, 2]
    noise = {}
    for law in ("tdc", "enkf_tde", "linear"):
        traces = run_batch(scenario, factory(law, {}), seeds)
        noise[law] = [tr.z - tr.nu[:-1] for tr in traces]
    serial = run(scenario, make_controller(ControllerSpec("kf_tde")), 1)
    for law in ("enkf_tde", "linear"):
        for a, b in zip(noise["tdc"], noise[law], strict=True):
            np.testing.assert_allclose(a, b, rtol=0, atol=1e-12)
    np.testing.assert_allclose(noise["tdc"][1], serial.z - serial.nu[:-1], rtol=0, atol=1e-12)
    assert not np.allclose(noise["tdc"][0], noise["tdc"][1])  # and seeds differ


class PlainLaw:
    """A researcher's single-seed controller: no batch protocol."""

    name = "plain"

    def reset(self, ctx):
        self.kp = ctx.kp

    def step(self, obs):
        return 100.0 * (obs.eta_r - 0.0) - 50.0 * obs.z


class TweakedTDC(TDCController):
    """A variant of the built-in law: its batch would not be its law."""

    def step(self, obs):
        return 0.5 * super().step(obs)


def test_controllers_without_a_batch_run_per_seed_unchanged():
    scenario = short("paper-case1")
    assert not supports_batch(PlainLaw())
    assert not supports_batch(TweakedTDC())
    assert not supports_batch(make_controller(ControllerSpec("mpc")))
    assert supports_batch(TDCController(estimator="enkf_classic"))
    assert supports_batch(TDCController()) and supports_batch(LinearController())
    for cls in (PlainLaw, TweakedTDC):
        traces = run_batch(scenario, cls, [0, 1])
        for seed, tr in zip([0, 1], traces, strict=True):
            serial = run(scenario, cls(), seed)
            assert not tr.batched
            np.testing.assert_array_equal(tr.tau, serial.tau)


def test_a_step_budget_runs_per_seed():
    """A step budget is a per-step time limit: it needs per-seed steps, which are timed."""
    traces = run_batch(short("paper-case1"), TDCController, [0, 1], step_budget_s=1.0)
    assert all(not tr.batched and len(tr.compute_ns) == tr.n_done for tr in traces)


def test_batched_trace_has_no_step_times_and_says_so(tmp_path):
    tr = run_batch(short("paper-case1"), TDCController, [0, 1])[1]
    row = run_metrics(tr)
    assert row["batched"] is True
    for key in ("step_us_mean", "step_us_median", "step_us_p95", "run_compute_s", "wall_s"):
        assert math.isnan(row[key]), key
    serial = run_metrics(run(short("paper-case1"), TDCController(), 1))
    assert serial["batched"] is False and serial["step_us_mean"] > 0

    def differ(a, b) -> bool:  # NaN (a window past the run's end) equals NaN here
        both_nan = isinstance(a, float) and isinstance(b, float) and math.isnan(a) and math.isnan(b)
        return a != b and not both_nan

    same = {k for k in row if k not in serial or differ(row[k], serial[k])}
    timing = {"step_us_mean", "step_us_median", "step_us_p95", "step_us_max"}
    assert same <= timing | {"run_compute_s", "wall_s", "batched"}
    tr.save(tmp_path / "t.npz")
    back = Trace.load(tmp_path / "t.npz")
    assert back.batched and len(back.compute_ns) == 0
    np.testing.assert_array_equal(back.eta, tr.eta)


@pytest.mark.parametrize("substeps", [1, 3])
def test_batched_plant_step_is_the_serial_step_bit_for_bit(substeps):
    """The compiled step core (the batch's plant) against model.Plant per seed: heading,
    current, big and non-finite states, a held command, each seed on its own plant (scaled
    added mass, drag, buoyancy); every number equal, not merely close."""
    from workbench.sim.batch_kernel import advance_seeds
    from workbench.sim.model import Plant
    from workbench.sim.step_core import Settings, plant_rows

    rng = np.random.default_rng(5)
    b = 40
    base = builtin_scenario("paper-case1")
    scales = rng.uniform(0.5, 2.0, (b, 3)).tolist()  # floats, as a scenario file gives them
    plants = [base.with_(added_mass_scale=m, drag_scale=k, buoyancy_scale=w).plant_vehicle()
              for m, k, w in scales]  # fmt: skip
    pos, vel, cur = (rng.standard_normal((b, 3)) * 10 for _ in range(3))
    tau = rng.standard_normal((b, 3)) * 300
    vel[0, 1], tau[1, 0], pos[2, 2] = np.inf, np.nan, -np.inf

    def flat(a):  # (B, 3) -> the core's axis-major (3B,)
        return np.ascontiguousarray(a.T).reshape(-1)

    s = Settings(b, substeps, 0.005, math.cos(0.7), math.sin(0.7), math.inf, False, False, 1.0)
    rows = tuple(np.array(r) for r in plant_rows(plants))
    p, v, c, t, zero = flat(pos), flat(vel), flat(cur), flat(tau), np.zeros(3 * b)
    live = np.ones(3 * b, dtype=bool)
    for _ in range(4):
        out, scratch = np.empty(3 * b), [np.empty(3 * b) for _ in range(4)]
        advance_seeds(s, rows, t, zero, c, zero, zero, np.zeros(3), live, p, v, *scratch[:2],
                      out, *scratch[2:])  # fmt: skip
        p = out
    for j in range(b):
        plant = Plant(plants[j], psi_c=0.7, dt=0.005)
        plant.pos, plant.vel_rel = pos[j].tolist(), vel[j].tolist()
        plant.set_current(cur[j])
        for _ in range(4):
            plant.advance(tau[j], substeps)
        np.testing.assert_array_equal(p.reshape(3, b)[:, j], plant.pos)
        np.testing.assert_array_equal(v.reshape(3, b)[:, j], plant.vel_rel)
