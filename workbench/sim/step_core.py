"""The true world between two controller calls, written once for the per-seed and batched loops.

After the controller's command tau(k), `advance` does, in this order:
  1. clips tau(k) to the thruster limit, adds the step's process noise in `force` mode, and
     holds the result (zero-order hold) while the plant integrates T/dt RK4 sub-steps of dt
     (`model.Plant` with heading held: drag acts on the velocity relative to the current c(k),
     which also carries the vehicle; position through J(psi_c));
  2. adds the process-noise kick sqrt(T) N(0, Q) to the velocity in `velocity` mode, N(0, Q) in
     `per_step` mode (`workbench.sim.seed_noise` scales the draws);
  3. gives nu(k+1) = relative velocity + c(k+1) (what a DVL measures), the next measurement
     z(k+1) = nu(k+1) + N(0, R), and counts the running lanes whose position error left the
     divergence bound (a NaN counts).

One function for one seed and for B seeds: `advance` works on B lanes held axis-major in flat
buffers (entry a * B + j is axis a of lane j) and is plain Python. `runner.run` calls it as it
is with B = 1 on lists of 3 floats (no numba import, no numpy call per step); `batch_kernel`
compiles the very same functions with numba for B seeds (no fastmath: the same IEEE operations
in the same order), so both loops do one seed's arithmetic identically, bit for bit.

Where a scenario field enters: what the true world is made of is read from the scenario once,
in `World.of` (the plant of each lane in `lane_vehicle`); each seed's noise and current are drawn
from its own streams by `workbench.sim.seed_noise.SeedNoise`. A new field that changes the true
world is read in `World.of` and used in `advance` (or in `SeedNoise`), and both loops have it.
Only the plant may differ between the lanes of one batch (`LANE_FIELDS`, `lane_key`); a plant
with a yaw model runs per seed (`advance_yaw`, `batchable`).
"""

from __future__ import annotations

import inspect
import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, NamedTuple

import numpy as np

from workbench.sim.model import Plant, VehicleParams
from workbench.sim.noise import VELOCITY_KICK_MODES
from workbench.sim.scenario import Scenario

# The scenario fields read per lane (through `lane_vehicle`): seeds of one batch may differ in
# these and in their name, nothing else (see `lane_key`).
LANE_FIELDS = ("added_mass_scale", "drag_scale", "buoyancy_scale")
ZERO3 = (0.0, 0.0, 0.0)
RUNNING = (True, True, True)  # the one lane of a per-seed run, once per axis


class Settings(NamedTuple):
    """The scalars `advance` reads (a tuple, so the compiled loop takes it as one argument)."""

    lanes: int
    substeps: int  # RK4 steps of dt per control period T
    dt: float
    cos_psi: float  # J(psi_c), body -> earth
    sin_psi: float
    tau_max: float  # thruster limit per axis; inf: none
    force_noise: bool  # process noise added to the held command
    velocity_kick: bool  # process noise added to the velocity after the step
    bound: float  # |position error| beyond this on any axis: diverged


@dataclass(frozen=True)
class World:
    """What the true world of a run is made of, read from its scenario (every field the two
    loops' plant, noise, current and sensor use, in one place)."""

    n_steps: int
    T: float
    dt: float
    substeps: int
    psi_c: float
    tau_max: float
    process_noise: str
    divergence_bound: float
    q: tuple[float, float, float]
    r: tuple[float, float, float]
    current: tuple[float, float, float]
    current_tau: float
    current_sigma: float
    measurement: str = "noisy"  # "true": the sensor returns nu itself (eq. 46 read literally)

    @classmethod
    def of(cls, scenario: Scenario) -> World:
        return cls(
            n_steps=scenario.n_steps,
            T=float(scenario.T),
            dt=float(scenario.dt),
            substeps=scenario.substeps,
            psi_c=scenario.psi_c,
            tau_max=float(scenario.tau_max),
            process_noise=scenario.process_noise,
            divergence_bound=float(scenario.divergence_bound),
            q=tuple(scenario.noise.q),
            r=tuple(scenario.noise.r),
            current=tuple(float(c) for c in scenario.current),
            current_tau=scenario.current_tau,
            current_sigma=scenario.current_sigma,
            measurement=scenario.measurement,
        )

    def settings(self, lanes: int) -> Settings:
        return Settings(
            lanes=lanes,
            substeps=self.substeps,
            dt=self.dt,
            cos_psi=math.cos(self.psi_c),
            sin_psi=math.sin(self.psi_c),
            tau_max=self.tau_max,
            force_noise=self.process_noise == "force",
            velocity_kick=self.process_noise in VELOCITY_KICK_MODES,
            bound=self.divergence_bound,
        )

    @property
    def has_current(self) -> bool:
        return any(self.current) or self.current_sigma != 0


def lane_vehicle(scenario: Scenario) -> VehicleParams:
    """The true plant of a lane: the nominal vehicle scaled by the scenario's LANE_FIELDS."""
    return scenario.plant_vehicle()


def batchable(scenario: Scenario) -> bool:
    """The compiled B-lane form holds heading; a plant with a yaw model runs per seed."""
    return not lane_vehicle(scenario).has_yaw


def lane_key(scenario: Scenario) -> str:
    """Scenarios with the same key can share one batch: they differ at most in their name and in
    LANE_FIELDS. No controller is told those (its context holds the nominal vehicle), so every
    seed's controller context, noise, reference and limits are the same. Computed once per
    scenario object (it is frozen; the key travels with it to a worker process): a study asks
    it when it groups the runs and a batch again when it checks them."""
    cached = scenario.__dict__.get("_lane_key")
    if cached is None:
        plain = scenario.with_(name="lane", **{f: 1.0 for f in LANE_FIELDS})
        cached = plain.digest()
        object.__setattr__(scenario, "_lane_key", cached)
    return cached


def plant_rows(vehicles: Sequence[VehicleParams]) -> tuple[list[float], ...]:
    """Each lane's vehicle as `advance` reads it, axis-major: 1 / m, linear drag, quadratic drag,
    and the restoring force g = [0, 0, -W] (model.Plant's per-axis constants)."""
    for p in {id(p): p for p in vehicles}.values():
        p.validate()
        if p.has_yaw:
            raise ValueError("the heading-hold step has no yaw model; use advance_yaw per seed")

    def rows(of) -> list[float]:
        return [of(p)[a] for a in range(3) for p in vehicles]

    return (
        rows(lambda p: (1.0 / p.m_u, 1.0 / p.m_v, 1.0 / p.m_w)),
        rows(lambda p: (p.k_u, p.k_v, p.k_w)),
        rows(lambda p: (p.k_uu, p.k_vv, p.k_ww)),
        rows(lambda p: (0.0, 0.0, -p.W)),
    )


# --- the step: plain Python, compiled unchanged by batch_kernel ----------------------------------
# Buffers hold 3B floats, axis-major; `live` holds each lane's flag once per axis (3B entries). A
# lane that is not live is held at rest (zero command, state zero) and never checked, so a stopped
# seed's numbers stay finite; they are never logged. A step with no sub-steps moves nothing: it
# applies only the command, the kick and the sensor (`start`, `advance_yaw` use that).


def advance(
    s: Settings,
    plant,
    cmd,
    proc,
    cur,
    cur_next,
    meas_next,
    ref_next,
    live,
    pos,
    vel,
    tnet,
    moved,
    pos_out,
    nu_out,
    z_out,
) -> int:
    """One control step of B lanes (module doc). `plant`: `plant_rows`; `cmd` tau(k), `proc`
    the step's process noise, `cur` / `cur_next` the body-frame current at k / k + 1,
    `meas_next` the measurement noise at k + 1, `ref_next` the reference position at k + 1 (3
    values, every lane); `pos` position at k, `vel` relative velocity (updated in place); `tnet`
    (the held command net of g) and `moved` are scratch. Writes position, nu and z at k + 1;
    returns the number of running lanes beyond the divergence bound (NaN is beyond).

    The RK4 is `model.axis_rk4` per axis, n_substeps times (`model.Plant.advance`), operation for
    operation; its inner loop runs over the lanes so that the compiled form is vectorised."""
    inv_m, drag, drag_q, g = plant
    b, n_sub, dt, c, sn, tau_max, force, kick, bound = s
    b, n_sub = int(b), int(n_sub)  # counts, also when `s` comes packed as floats
    n = 3 * b
    for i in range(n):  # the command held over the step: clipped, plus `force` noise
        if live[i]:
            t = cmd[i]
            if t > tau_max:
                t = tau_max
            elif t < -tau_max:
                t = -tau_max
            if force:
                t = t + proc[i]
        else:
            t = 0.0
            vel[i] = 0.0
        tnet[i] = t - g[i]
        moved[i] = 0.0
    half = 0.5 * dt
    sixth = dt / 6.0
    for _ in range(n_sub):
        for i in range(n):
            v, t, k, kq, im = vel[i], tnet[i], drag[i], drag_q[i], inv_m[i]
            a1 = (t - (k + kq * abs(v)) * v) * im
            v2 = v + half * a1
            a2 = (t - (k + kq * abs(v2)) * v2) * im
            v3 = v + half * a2
            a3 = (t - (k + kq * abs(v3)) * v3) * im
            v4 = v + dt * a3
            a4 = (t - (k + kq * abs(v4)) * v4) * im
            vel[i] = v + sixth * (a1 + 2.0 * a2 + 2.0 * a3 + a4)
            moved[i] = moved[i] + sixth * (v + 2.0 * v2 + 2.0 * v3 + v4)
    span = n_sub * dt
    rx, ry, rz = ref_next[0], ref_next[1], ref_next[2]
    outside = 0
    for j in range(b):
        x, y, z = j, b + j, 2 * b + j
        dx = moved[x] + cur[x] * span  # the current's drift, then J(psi_c) to the earth frame
        dy = moved[y] + cur[y] * span
        dz = moved[z] + cur[z] * span
        if live[j]:
            px = pos[x] + c * dx - sn * dy
            py = pos[y] + sn * dx + c * dy
            pz = pos[z] + dz
            if not (
                -bound <= rx - px <= bound
                and -bound <= ry - py <= bound
                and -bound <= rz - pz <= bound
            ):
                outside += 1
        else:
            px = 0.0 + c * dx - sn * dy
            py = 0.0 + sn * dx + c * dy
            pz = 0.0 + dz
        pos_out[x], pos_out[y], pos_out[z] = px, py, pz
        u, v, w = vel[x], vel[y], vel[z]
        if kick:
            u, v, w = u + proc[x], v + proc[y], w + proc[z]
            vel[x], vel[y], vel[z] = u, v, w
        u, v, w = u + cur_next[x], v + cur_next[y], w + cur_next[z]
        nu_out[x], nu_out[y], nu_out[z] = u, v, w
        z_out[x], z_out[y], z_out[z] = u + meas_next[x], v + meas_next[y], w + meas_next[z]
    return outside


def start(
    step, s: Settings, plant, cur0, meas0, ref0, zeros, idle, vel, tnet, moved, pos, nu, z
) -> None:
    """The world at t_0 through `step` (`advance`, interpreted or compiled): a step of no length
    from rest, no lane checked: position 0, nu(0) = c(0), z(0) = nu(0) + noise(0)."""
    at_rest = s._replace(substeps=0, velocity_kick=False)
    step(at_rest, plant, zeros, zeros, cur0, cur0, meas0, ref0, idle, zeros, vel, tnet, moved,
         pos, nu, z)  # fmt: skip


NO_PLANT = (ZERO3, ZERO3, ZERO3, ZERO3)  # plant_rows of a step with no sub-steps and g = 0


# `advance`'s buffers (its arguments after the plant), by name: `advance_yaw` takes them as they
# come and reads four of them
BUFFERS = tuple(inspect.signature(advance).parameters)[2:]
_CUR, _POS, _VEL, _TNET = (BUFFERS.index(n) for n in ("cur", "pos", "vel", "tnet"))


def advance_yaw(s: Settings, plant: Plant, *buffers: Any) -> int:
    """`advance` for one seed whose plant has a yaw model, with `advance`'s buffers: `plant` (a
    model.Plant, which holds the state) integrates the 4-DOF eqs. (1)-(2) under the command
    `advance` holds, and the kick, the current, the sensor and the bound are `advance`'s (steps
    of no length), the second from the plant's position."""
    still = s._replace(substeps=0)
    advance(still._replace(velocity_kick=False), NO_PLANT, *buffers)
    vel = buffers[_VEL]
    plant.set_current(buffers[_CUR])
    plant.advance(buffers[_TNET], s.substeps)  # the held command (g = 0 above)
    vel[:] = plant.vel_rel
    at_plant = (*buffers[:_POS], plant.pos, *buffers[_POS + 1 :])
    outside = advance(still, NO_PLANT, *at_plant)
    plant.vel_rel = list(vel)
    return outside


def divergence_reason(
    pos: Sequence[float], nu: Sequence[float], ref: Sequence[float], bound: float
) -> str:
    """Why a lane stopped as diverged (pos, nu, ref: its 3 values at that step)."""
    if all(math.isfinite(c) for c in (*pos, *nu)):
        worst = max(abs(ref[i] - pos[i]) for i in range(3))
        return f"position error {worst:.3g} m beyond the bound {bound:g} m"
    return "non-finite vehicle state"


def plant_rotation(psi_c: float) -> np.ndarray:
    """J(psi_c) for x, y, z (body -> earth)."""
    c, s = math.cos(psi_c), math.sin(psi_c)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
