"""A gymnasium environment of the workbench's closed loop, and a policy as a controller.

    import gymnasium, workbench.gym
    env = gymnasium.make("auv_workbench/PaperCase1-v0")          # or workbench.gym.AUVEnv(...)
    obs, info = env.reset(seed=0)
    obs, reward, terminated, truncated, info = env.step(env.action_space.sample())

`AUVEnv(scenario, seed)` is the runner's loop with the agent in the controller's place: the
same per-step core (`workbench.sim.step_core`), noise streams and seeds, so a policy that returns
a built-in law's commands gives the runner's trajectory bit for bit.

Observation (a Dict of float64 arrays, what a controller sees, never the true state):
  `t` (1,) s; `z` (3,) the measured body velocity; `eta_r`, `v_r`, `a_r` the reference at t_k
  and `eta_r_next`, `v_r_next`, `a_r_next` at t_k+1 (earth frame); `eta_hat` (3,) the
  position dead-reckoned from the measurements (position is never measured). With
  `oracle=True` also `oracle_v_prev`, the true velocity at t_k-1 (what a controller that
  declares `needs_oracle` is given; information no real vehicle has).
Action: the body-frame force (3,) in N, held for one period T; clipped to the scenario's
  thruster limit `tau_max` (the action space's bounds; unbounded where the scenario has none).
Reward per step: -(error_weight * |eta_r - eta|^2 + effort_weight * |tau|^2) at t_k+1, the
  true position error in m (the environment's judgement, never observed) and the applied
  command in N; weights are options (1/m^2 and 1/N^2).
Termination: `terminated` when the vehicle diverges (a position error beyond the scenario's
  `divergence_bound`, or a non-finite state, as the runner); `truncated` at the end of the
  scenario's duration.

Needs the optional extra: `pip install auv-workbench[gym]`.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from controllers.api import ControlContext, DeadReckoning, Observation
from workbench.api import SEED_LIMIT, check_seed
from workbench.errors import UserError
from workbench.sim.model import Plant
from workbench.sim.scenario import Scenario, builtin_scenario, load_scenario
from workbench.sim.seed_noise import SeedNoise
from workbench.sim.step_core import (
    NO_PLANT,
    RUNNING,
    ZERO3,
    World,
    advance,
    advance_yaw,
    lane_vehicle,
    plant_rotation,
    plant_rows,
)
from workbench.sim.step_core import start as start_world
from workbench.sim.streams import streams

try:
    import gymnasium
    from gymnasium import spaces
except ImportError as exc:  # pragma: no cover - the optional extra is missing
    raise ImportError("workbench.gym needs gymnasium: pip install 'auv-workbench[gym]'") from exc

REFERENCE_KEYS = ("eta_r", "v_r", "a_r", "eta_r_next", "v_r_next", "a_r_next")
# registered ids -> built-in scenario
ENV_IDS = {
    "auv_workbench/PaperCase1-v0": "paper-case1",
    "auv_workbench/PaperCase2-v0": "paper-case2",
    "auv_workbench/PaperCase3-v0": "paper-case3",
    "auv_workbench/NoiseFree-v0": "noise-free",
}


def _scenario(value: str | Path | Scenario) -> Scenario:
    if isinstance(value, Scenario):
        return value
    text = str(value)
    return load_scenario(text) if text.endswith(".toml") else builtin_scenario(text)


def _vector_box(limit: float = math.inf) -> spaces.Box:
    return spaces.Box(-limit, limit, shape=(3,), dtype=np.float64)


class AUVEnv(gymnasium.Env):
    """One run of `scenario` per episode; see the module docstring for the spaces."""

    metadata: dict[str, Any] = {"render_modes": []}

    def __init__(
        self,
        scenario: str | Path | Scenario = "paper-case1",
        seed: int | None = None,
        *,
        error_weight: float = 1.0,
        effort_weight: float = 1e-6,
        oracle: bool = False,
    ) -> None:
        self.scenario = _scenario(scenario)
        self.seed = self.scenario.seed if seed is None else check_seed(seed)
        for name, w in (("error_weight", error_weight), ("effort_weight", effort_weight)):
            if isinstance(w, bool) or not isinstance(w, int | float) or not 0 <= w < math.inf:
                raise UserError(f"{name}={w!r}: allowed a finite number >= 0")
        self.error_weight, self.effort_weight = float(error_weight), float(effort_weight)
        self.oracle = bool(oracle)
        keys = ["z", *REFERENCE_KEYS, "eta_hat", *(["oracle_v_prev"] if oracle else [])]
        self.observation_space = spaces.Dict(
            {"t": spaces.Box(0.0, math.inf, shape=(1,), dtype=np.float64)}
            | {key: _vector_box() for key in keys}
        )
        self.action_space = _vector_box(self.scenario.tau_max)
        self._episodes = 0
        self.run_seed = self.seed

    # --- gymnasium API ------------------------------------------------------------------------

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
        """A new run: `seed` (or, for the first episode, the one given to the constructor;
        afterwards one drawn from the environment's own generator) seeds the run's streams
        exactly as `run(scenario, controller, seed=...)` does."""
        if seed is not None:
            seed = check_seed(seed)
            super().reset(seed=seed)
            run_seed = seed
        elif self._episodes == 0:
            super().reset(seed=self.seed)
            run_seed = self.seed
        else:
            super().reset()
            run_seed = int(self.np_random.integers(0, SEED_LIMIT))
        self._episodes += 1
        self.run_seed = run_seed
        self._start(run_seed)
        return self._observation(), self._info()

    def step(self, action: Any) -> tuple[dict[str, np.ndarray], float, bool, bool, dict[str, Any]]:
        if self.k >= self.n or self.done:
            raise RuntimeError("step after the episode ended: call reset()")
        cmd = _command(action)
        k, limit = self.k, self.scenario.tau_max
        applied = [min(max(c, -limit), limit) for c in cmd]  # what the core holds, for the reward
        self.dead_reckoning.advance(self.z)  # eta_hat(k+1) from z(k), as a raw-measurement law
        self.prev_nu = self.nu
        pos, nu, z_next = [0.0, 0.0, 0.0], [0.0, 0.0, 0.0], [0.0, 0.0, 0.0]
        outside = self.step_world(
            self.settings, self.plant, cmd, self.proc[k], self.cur[k], self.cur[k + 1],
            self.meas[k + 1], self.pos_list[k + 1], RUNNING, self.pos, self.vel, self.tnet,
            self.moved, pos, nu, z_next,
        )  # fmt: skip
        self.pos, self.nu, self.z = pos, nu, np.array(z_next)
        self.eta_log.append(pos)
        self.k = k + 1
        diverged = bool(outside)
        self.done = diverged or self.k >= self.n
        ref = self.pos_list[k + 1]
        sq = sum((ref[i] - pos[i]) ** 2 for i in range(3))
        reward = -(self.error_weight * sq + self.effort_weight * sum(c * c for c in applied))
        if not math.isfinite(reward):  # a non-finite state: the worst finite reward
            reward = -float(np.finfo(float).max)
        truncated = not diverged and self.k >= self.n
        return self._observation(), float(reward), diverged, truncated, self._info()

    # --- what the runner does before and around the controller ------------------------------

    def _start(self, seed: int) -> None:
        """The runner's world at t_0 (workbench.sim.step_core): the same noise, current and
        plant for this seed, z(0) measured."""
        sc = self.scenario
        rngs = streams(seed)
        self.n, T = sc.n_steps, sc.T
        pos_r, vel_r, acc_r = sc.reference.sample(np.arange(self.n + 2) * T)
        self.times = [k * T for k in range(self.n + 1)]
        self.pos_rows, self.vel_rows, self.acc_rows = list(pos_r), list(vel_r), list(acc_r)
        self.pos_list = pos_r.tolist()
        world = World.of(sc)
        self.settings = world.settings(1)
        self.proc, self.cur, self.meas = SeedNoise(world, [rngs], chunk=self.n).lists()
        vehicle = lane_vehicle(sc)
        if vehicle.has_yaw:  # the 4-DOF plant holds its own state
            self.step_world = advance_yaw
            self.plant = Plant(vehicle, psi_c=world.psi_c, dt=world.dt)
        else:
            self.step_world, self.plant = advance, plant_rows([vehicle])
        self.pos, self.vel, self.tnet, self.moved, self.nu, z0 = ([0.0, 0.0, 0.0] for _ in range(6))
        start_world(advance, self.settings, NO_PLANT, self.cur[0], self.meas[0], self.pos_list[0],
                    ZERO3, (False, False, False), self.vel, self.tnet, self.moved, self.pos,
                    self.nu, z0)  # fmt: skip
        self.z = np.array(z0)
        self.prev_nu = self.nu
        self.dead_reckoning = DeadReckoning(T=T, J=plant_rotation(sc.psi_c))
        self.eta_log = [self.pos]
        self.k, self.done = 0, False

    def _observation(self) -> dict[str, np.ndarray]:
        k = self.k  # at the end (k = n) z is the last measurement; the reference has k + 1
        obs = {
            "t": np.array([self.times[self.k]]),
            "z": self.z.copy(),
            "eta_r": self.pos_rows[k].copy(),
            "v_r": self.vel_rows[k].copy(),
            "a_r": self.acc_rows[k].copy(),
            "eta_r_next": self.pos_rows[k + 1].copy(),
            "v_r_next": self.vel_rows[k + 1].copy(),
            "a_r_next": self.acc_rows[k + 1].copy(),
            "eta_hat": np.array(self.dead_reckoning.eta_hat, dtype=float),
        }
        if self.oracle:
            obs["oracle_v_prev"] = np.array(self.prev_nu)
        return obs

    def _info(self) -> dict[str, Any]:
        return {"k": self.k, "seed": self.run_seed}

    def trajectory(self) -> np.ndarray:
        """The true earth positions of this episode so far, (k + 1, 3): for plots and tests,
        never part of the observation."""
        return np.array(self.eta_log, dtype=float).reshape(-1, 3)


class PolicyController:
    """A callable `obs -> action` (a trained agent, a hand-written policy) as a controller.

    `obs` is the environment's observation dict built from the controller's `Observation`
    (the same keys and arithmetic as AUVEnv, dead reckoning included), so a policy trained in
    AUVEnv drops into `run`, studies and `check-controller` unchanged. A subclass with a
    `name` and a constructor without arguments can be named in a study
    (`examples/gym_policy.py`). `oracle=True` declares `needs_oracle` and adds
    `oracle_v_prev` to the observation, as in `AUVEnv(..., oracle=True)`."""

    name = "policy"

    def __init__(self, policy: Callable[[dict[str, np.ndarray]], Any], oracle: bool = False):
        if not callable(policy):
            raise UserError(f"policy={policy!r}: expected a callable obs -> action")
        self.policy = policy
        self.needs_oracle = bool(oracle)
        self.dead_reckoning = DeadReckoning()

    def reset(self, ctx: ControlContext) -> None:
        self.dead_reckoning.reset(ctx)
        self.z_prev: np.ndarray | None = None

    def step(self, obs: Observation) -> np.ndarray:
        if self.z_prev is not None:
            self.dead_reckoning.advance(self.z_prev)
        self.z_prev = obs.z
        view = {
            "t": np.array([obs.t]),
            "z": np.array(obs.z, dtype=float),
            **{key: np.array(getattr(obs, key), dtype=float) for key in REFERENCE_KEYS},
            "eta_hat": np.array(self.dead_reckoning.eta_hat, dtype=float),
        }
        if self.needs_oracle:
            view["oracle_v_prev"] = np.array(obs.oracle_v_prev, dtype=float)
        return np.asarray(self.policy(view), dtype=float)


def _command(action: Any) -> list[float]:
    arr = np.asarray(action, dtype=float)
    if arr.shape != (3,):
        raise ValueError(f"action of shape {arr.shape}: expected (3,) forces in N")
    cmd = arr.tolist()
    if not all(math.isfinite(c) for c in cmd):
        raise ValueError(f"action {cmd}: forces must be finite")
    return cmd


def register_envs() -> None:
    """Register the ids of `ENV_IDS` with gymnasium (done on import; repeating is harmless)."""
    for env_id, scenario in ENV_IDS.items():
        if env_id not in gymnasium.registry:
            gymnasium.register(env_id, entry_point=AUVEnv, kwargs={"scenario": scenario})


register_envs()
