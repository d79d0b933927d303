"""Controllers that break one rule of the contract each (tests/test_contract.py), loaded by path.
Each is the plain PD law of `_PD`, correct but for the one rule it breaks."""

from __future__ import annotations

import time

import numpy as np


class _PD:
    name = "contract_pd"

    def reset(self, ctx) -> None:
        self.kp, self.kd = np.asarray(ctx.kp, float), np.asarray(ctx.kd, float)
        self.T = ctx.T
        self.r = np.asarray(ctx.r, float)
        self.eta_hat = np.zeros(3)

    def law(self, obs, v_hat) -> np.ndarray:
        tau = self.kp * (obs.eta_r - self.eta_hat) + self.kd * (obs.v_r - v_hat)
        self.eta_hat = self.eta_hat + self.T * v_hat
        return tau

    def step(self, obs) -> np.ndarray:
        return self.law(obs, obs.z)


class GoodPD(_PD):
    name = "good_pd"


class ClassState(_PD):
    """Keeps its position estimate on the class: instances share it."""

    name = "class_state"
    shared = np.zeros(3)

    def reset(self, ctx) -> None:
        super().reset(ctx)
        ClassState.shared = np.zeros(3)

    def step(self, obs) -> np.ndarray:
        tau = self.kp * (obs.eta_r - ClassState.shared) + self.kd * (obs.v_r - obs.z)
        ClassState.shared = ClassState.shared + self.T * obs.z
        return tau


class NoResetHistory(_PD):
    """Builds its estimate in __init__ and never clears it in reset."""

    name = "no_reset_history"

    def __init__(self) -> None:
        self.eta_hat = np.zeros(3)

    def reset(self, ctx) -> None:
        self.kp, self.kd = np.asarray(ctx.kp, float), np.asarray(ctx.kd, float)
        self.T = ctx.T


class WrongShapeCase3(_PD):
    """Returns 2 forces when the measurement noise is that of the paper's case 3."""

    name = "wrong_shape_case3"

    def step(self, obs) -> np.ndarray:
        tau = self.law(obs, obs.z)
        return tau[:2] if np.allclose(self.r, (0.09, 1.0, 0.81)) else tau


class SneakyOracle(_PD):
    """Uses the true velocity whenever it is there, without declaring needs_oracle."""

    name = "sneaky_oracle"

    def step(self, obs) -> np.ndarray:
        v = obs.oracle_v_prev if obs.oracle_v_prev is not None else obs.z
        return self.law(obs, v)


class ClaimsOracle(_PD):
    """Declares needs_oracle (so its results are labelled) but never uses it."""

    name = "claims_oracle"
    needs_oracle = True


_steps_taken = 0  # module-level: shared by every instance and every run in one process


class ModuleCounter(_PD):
    """Counts its steps in a module variable, and its gain drifts with the count."""

    name = "module_counter"

    def step(self, obs) -> np.ndarray:
        global _steps_taken
        _steps_taken += 1
        return self.law(obs, obs.z) * (1.0 + 1e-9 * _steps_taken)


class GlobalRandom(_PD):
    """Dithers its command with numpy's global random state instead of ctx.rng (seeded here, so
    its runs are reproducible in a fresh process: only the global state gives it away)."""

    name = "global_random"

    def reset(self, ctx) -> None:
        super().reset(ctx)
        np.random.seed(0)

    def step(self, obs) -> np.ndarray:
        return self.law(obs, obs.z) + 1e-6 * np.random.standard_normal(3)


class WallClockGap(_PD):
    """Treats a long wall-clock gap between two steps as a missed sample (halves its gain)."""

    name = "wall_clock_gap"

    def reset(self, ctx) -> None:
        super().reset(ctx)
        self.last = None

    def step(self, obs) -> np.ndarray:
        now = time.perf_counter()
        gap = self.last is not None and now - self.last > 0.3
        self.last = now
        tau = self.law(obs, obs.z)
        return 0.5 * tau if gap else tau


class LateNaN(_PD):
    """Correct for 5 s, then returns NaN: only a run longer than the old 2-s default sees it."""

    name = "late_nan"

    def step(self, obs) -> np.ndarray:
        tau = self.law(obs, obs.z)
        return np.full(3, np.nan) if obs.t >= 5.0 else tau


class UnseededGlobalRandom(_PD):
    """Dithers its command with numpy's global random state, never seeded: not reproducible."""

    name = "unseeded_global_random"

    def step(self, obs) -> np.ndarray:
        return self.law(obs, obs.z) + 1e-3 * np.random.standard_normal(3)


class OwnGenerator(_PD):
    """Dithers its command from a generator of its own, seeded by the operating system: no
    global state changes, but two fresh instances on one seed differ."""

    name = "own_generator"

    def reset(self, ctx) -> None:
        super().reset(ctx)
        self.noise = np.random.default_rng()

    def step(self, obs) -> np.ndarray:
        return self.law(obs, obs.z) + 1e-3 * self.noise.standard_normal(3)


class TwoForces(_PD):
    """Returns 2 forces from its first step on: no run gets a command."""

    name = "two_forces"

    def step(self, obs) -> np.ndarray:
        return self.law(obs, obs.z)[:2]


class RaggedList(_PD):
    """Returns a ragged list (numpy would say "inhomogeneous shape" if it were made an array)."""

    name = "ragged_list"

    def step(self, obs) -> list:
        tau = self.law(obs, obs.z)
        return [tau[0], [tau[1], tau[2]]]
