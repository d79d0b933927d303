"""The step core: one source for the per-seed and batched loops, what it does, where fields go."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from workbench.sim import step_core
from workbench.sim.batch import can_batch, lane_key, run_batch
from workbench.sim.batch_kernel import advance_seeds
from workbench.sim.model import Plant, VehicleParams
from workbench.sim.noise import PAPER_CASES
from workbench.sim.reference import StepReference
from workbench.sim.registry import ControllerSpec, make_controller
from workbench.sim.runner import run
from workbench.sim.scenario import Scenario, builtin_scenario
from workbench.sim.seed_noise import SeedNoise
from workbench.sim.step_core import Settings, World, advance, plant_rows
from workbench.sim.streams import streams

B = 7


def inputs(seed: int, b: int = B) -> dict:
    """Random lanes: own plants, states (some huge), commands beyond a limit, noise, current."""
    rng = np.random.default_rng(seed)
    base = builtin_scenario("paper-case1")
    scales = rng.uniform(0.5, 2.0, (b, 3)).tolist()
    vehicles = [
        base.with_(added_mass_scale=m, drag_scale=k, buoyancy_scale=w).plant_vehicle()
        for m, k, w in scales
    ]
    flat = (b * 3,)
    return {
        "vehicles": vehicles,
        "cmd": rng.standard_normal(flat) * 100,
        "proc": rng.standard_normal(flat),
        "cur": rng.standard_normal(flat) * 0.2,
        "cur_next": rng.standard_normal(flat) * 0.2,
        "meas": rng.standard_normal(flat),
        "ref": rng.standard_normal(3),
        "pos": rng.standard_normal(flat) * np.r_[np.ones(3 * b - 1), 1e6],
        "vel": rng.standard_normal(flat),
        "live": np.tile(rng.uniform(size=b) > 0.25, 3),
    }


def settings(b: int, mode: str, substeps: int = 2) -> Settings:
    return Settings(b, substeps, 0.01, math.cos(0.4), math.sin(0.4), 60.0,
                    mode == "force", mode == "velocity", 5.0)  # fmt: skip


def step(fn, s: Settings, x: dict, as_lists: bool) -> tuple:
    """One call of `fn` (advance, interpreted or compiled) on x; its outputs and state."""
    conv = (lambda a: a.tolist()) if as_lists else (lambda a: np.array(a))
    rows = tuple(conv(np.array(r)) for r in plant_rows(x["vehicles"]))
    vel = conv(x["vel"])
    n = len(x["cmd"])
    out = [conv(np.zeros(n)) for _ in range(5)]
    args = [conv(x[k]) for k in ("cmd", "proc", "cur", "cur_next", "meas", "ref", "live")]
    count = fn(s, rows, *args, conv(x["pos"]), vel, out[0], out[1], out[2], out[3], out[4])
    return count, np.array(vel), *(np.array(o) for o in out[2:])


@pytest.mark.parametrize("mode", ["none", "force", "velocity"])
def test_the_interpreted_and_the_compiled_step_are_the_same_numbers(mode) -> None:
    """The per-seed runner interprets `advance` on lists, a batch runs its numba compile on
    arrays: every output equal, bit for bit, for a batch and for each of its lanes alone."""
    for seed in range(3):
        x = inputs(seed)
        s = settings(B, mode)
        compiled = step(advance_seeds, s, x, as_lists=False)
        interpreted = step(advance, s, x, as_lists=True)
        assert compiled[0] == interpreted[0]
        for a, b in zip(compiled[1:], interpreted[1:], strict=True):
            np.testing.assert_array_equal(a, b)
        for j in range(B):  # lane j as a batch of one, as the per-seed runner steps it
            one = {k: v for k, v in x.items() if k != "vehicles"}
            one = {k: (v if k == "ref" else v.reshape(3, B)[:, j].copy()) for k, v in one.items()}
            alone = step(advance, settings(1, mode), {**one, "vehicles": [x["vehicles"][j]]}, True)
            for a, b in zip(compiled[1:], alone[1:], strict=True):
                np.testing.assert_array_equal(a.reshape(3, B)[:, j], b)


def test_the_step_is_the_plant_under_a_clipped_noisy_command_and_the_sensor() -> None:
    """What `advance` promises, against model.Plant and plain arithmetic (one running lane)."""
    x = inputs(4, b=1)
    x["live"][:] = True
    x["cmd"] = np.array([500.0, -20.0, -900.0])  # two beyond the 60 N limit
    p = x["vehicles"][0]
    for mode in ("none", "force", "velocity"):
        count, vel, pos, nu, z = step(advance, settings(1, mode), x, as_lists=True)
        held = np.clip(x["cmd"], -60.0, 60.0) + (x["proc"] if mode == "force" else 0.0)
        plant = Plant(p, psi_c=0.4, dt=0.01)
        plant.pos, plant.vel_rel = x["pos"].tolist(), x["vel"].tolist()
        plant.set_current(x["cur"])
        plant.advance(held, 2)
        kick = x["proc"] if mode == "velocity" else 0.0
        np.testing.assert_array_equal(pos, plant.pos)
        np.testing.assert_array_equal(vel, np.array(plant.vel_rel) + kick)
        np.testing.assert_array_equal(nu, vel + x["cur_next"])
        np.testing.assert_array_equal(z, nu + x["meas"])
        assert count == int(np.abs(x["ref"] - pos).max() > 5.0)


def test_a_stopped_lane_is_held_at_rest_and_never_counted() -> None:
    x = inputs(5)
    x["pos"][:] = 1e9  # every lane far beyond the bound
    x["live"] = np.tile(np.arange(B) % 2 == 0, 3)
    count, vel, pos, nu, z = step(advance_seeds, settings(B, "none"), x, as_lists=False)
    assert count == len(range(0, B, 2))
    stopped = ~x["live"]
    assert np.isfinite(pos[stopped]).all() and np.abs(pos[stopped]).max() < 1.0


def test_seed_noise_in_chunks_is_each_seeds_own_draw() -> None:
    """A batch draws its seeds' noise in chunks, a per-seed run at once: the same numbers,
    and the documented ones (standard normals of the seed's own stream, scaled)."""
    sc = builtin_scenario("paper-case2").with_(
        duration=0.5, steady_start=0.2, process_noise="velocity", psi_c=0.3,
        current=(0.2, -0.1, 0.05), current_tau=2.0, current_sigma=0.1,
    )  # fmt: skip
    world, n, seeds = World.of(sc), sc.n_steps, [3, 8, 1]
    batch = SeedNoise(world, [streams(s) for s in seeds], chunk=7)
    rows = [[np.array(a) for a in batch.at(k)] for k in range(n)]
    for j, seed in enumerate(seeds):
        proc, cur, meas = SeedNoise(world, [streams(seed)], chunk=n).lists()
        for k in range(n):
            got = [a.reshape(3, len(seeds))[:, j] for a in rows[k]]
            np.testing.assert_array_equal(got[0], proc[k])
            np.testing.assert_allclose(got[1], cur[k], rtol=0, atol=1e-15)
            np.testing.assert_allclose(got[2], cur[k + 1], rtol=0, atol=1e-15)
            np.testing.assert_array_equal(got[3], meas[k + 1])
        rng = streams(seed)
        want_meas = rng["measurement"].standard_normal((n, 3)) * np.sqrt(sc.noise.r_array)
        np.testing.assert_array_equal(np.array(meas[:n]), want_meas)
        assert meas[n] == [0.0, 0.0, 0.0]
        want_proc = rng["process"].standard_normal((n, 3)) * np.sqrt(sc.noise.q_array * sc.T)
        np.testing.assert_allclose(np.array(proc[:n]), want_proc, rtol=1e-15, atol=0)
        a = math.exp(-sc.T / 2.0)
        gm, earth = np.zeros(3), []
        for w in rng["current"].standard_normal((n + 1, 3)):
            earth.append(np.array(sc.current) + gm)
            gm = a * gm + 0.1 * math.sqrt(1 - a * a) * w
        np.testing.assert_allclose(cur, np.array(earth) @ step_core.plant_rotation(0.3), atol=1e-15)


# A changed value for every scenario field (a new field must be added here, and so be placed:
# read per lane, or part of what every seed of a batch shares).
CHANGED: dict[str, dict] = {
    "name": {"name": "other"},
    "seed": {"seed": 9},
    "added_mass_scale": {"added_mass_scale": 2.0},
    "drag_scale": {"drag_scale": 0.5},
    "buoyancy_scale": {"buoyancy_scale": 3.0},
    "vehicle": {"vehicle": VehicleParams(m_u=400.0)},
    "noise": {"noise": PAPER_CASES[2]},
    "noise_case": {"noise_case": None},
    "process_noise": {"process_noise": "force"},
    "reference": {"reference": StepReference()},
    "dt": {"dt": 0.005},
    "T": {"T": 0.02},
    "duration": {"duration": 50.0},
    "steady_start": {"steady_start": 10.0},
    "kp": {"kp": (1.0, 2.0, 3.0)},
    "kd": {"kd": (1.0, 2.0, 3.0)},
    "psi_c": {"psi_c": 0.2},
    "tau_max": {"tau_max": 100.0},
    "current": {"current": (0.1, 0.0, 0.0)},
    "current_tau": {"current_tau": 5.0},
    "current_sigma": {"current_tau": 5.0, "current_sigma": 0.1},
    "divergence_bound": {"divergence_bound": 10.0},
    "position": {"position": "measured"},
    "position_sigma": {"position": "measured", "position_sigma": 0.1},
    "measurement": {"measurement": "true"},
}
PER_LANE = {"name", "seed", *step_core.LANE_FIELDS}  # may differ between the seeds of a batch


def test_only_the_fields_read_per_lane_may_differ_within_a_batch() -> None:
    base = builtin_scenario("paper-case1")
    assert set(CHANGED) == {f.name for f in dataclasses.fields(Scenario)}
    for name, change in CHANGED.items():
        other = base.with_(**change)
        same = lane_key(other) == lane_key(
            base.with_(**{k: v for k, v in change.items() if k != name})
        )
        assert same == (name in PER_LANE), name
        if name in step_core.LANE_FIELDS:  # and the core reads it per lane: the plant
            assert step_core.lane_vehicle(other) != step_core.lane_vehicle(base), name


def yaw_free_vehicle(with_yaw: bool) -> VehicleParams:
    """m_u = m_v: no Munk moment, so a yaw model at rest stays there (r = 0) and the 4-DOF plant
    is the heading-hold one up to rounding."""
    yaw = {"I_r": 50.0, "k_r": 20.0, "k_rr": 40.0} if with_yaw else {}
    return VehicleParams(m_u=639.6, **yaw)


def test_a_yaw_plant_runs_per_seed_through_the_same_command_noise_and_sensor() -> None:
    sc = builtin_scenario("paper-case3").with_(
        duration=1.0, steady_start=0.5, process_noise="force", tau_max=40.0,
        reference=StepReference(target=(1.0, 0.5, 0.2)),
    )  # fmt: skip
    spec = ControllerSpec("tdc")
    for mode in ("force", "velocity"):
        flat, yaw = (sc.with_(process_noise=mode, vehicle=yaw_free_vehicle(w)) for w in (0, 1))
        assert can_batch(flat, make_controller(spec)) and not can_batch(yaw, make_controller(spec))
        a = run(flat, make_controller(spec), seed=2)
        (b,) = run_batch(yaw, lambda: make_controller(spec), [2])
        assert not b.batched and a.status == b.status == "ok"
        for name in ("eta", "nu", "tau", "z", "v_hat"):
            np.testing.assert_allclose(getattr(b, name), getattr(a, name), rtol=1e-9, atol=1e-12)
