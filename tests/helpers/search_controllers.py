"""Controllers with a planted answer for the search tests (loaded by path).

Both hold position with the same stiff PD law (their own gains, a critically damped x axis for
the paper vehicle) on the measured velocity and the position dead-reckoned from it, as the
paper's laws do; the tests use scenarios with a constant target and very small noise.

- `ShiftedPD` tracks the reference shifted along x by (a - 0.3)^2 + (b - 0.7)^2: its steady
  RMS error in x is that smooth function of its two options, plus the tiny noise and the
  steady offset of the PD under no current (zero): the optimum is at a = 0.3, b = 0.7.
- `LimitedPD`, from `arm_s` on (when its start-up transient is over), clips each force to
  `limit` N, and at the limit it gives up (commands nothing), so the current sweeps the
  vehicle away and the run diverges. It is at the limit then only when the drag the current
  puts on the plant exceeds the limit: drag_scale x (16 c + 229.4 c^2) > limit for a current
  c along x (the paper vehicle's surge drag). `FAILURE_LIMIT` is that drag at drag_scale 1.7
  and 0.5 m/s, so on the box drag_scale 0.5..2, current 0..0.5 m/s it fails only where
  drag_scale > 1.7 and the current exceeds 0.3 m/s (at drag_scale 2, above 0.458 m/s).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

KP = np.array([400.0, 400.0, 400.0])
KD = np.array([800.0, 1000.0, 1000.0])
OPTIMUM = (0.3, 0.7)
SURGE_DRAG = (16.0, 229.4)  # linear N s/m, quadratic N s^2/m^2 (Table 2, x)


def surge_drag(drag_scale: float, current: float) -> float:
    lin, quad = SURGE_DRAG
    return drag_scale * (lin * current + quad * current * current)


FAILURE_LIMIT = surge_drag(1.7, 0.5)


def shift(a: float, b: float) -> float:
    return (a - OPTIMUM[0]) ** 2 + (b - OPTIMUM[1]) ** 2


class _HoldPD:
    def reset(self, ctx) -> None:
        self.T = ctx.T
        self.eta_hat = np.zeros(3)

    def pd(self, obs, target) -> np.ndarray:
        v_hat = np.asarray(obs.z, float)
        tau = KP * (target - self.eta_hat) + KD * (np.asarray(obs.v_r, float) - v_hat)
        self.eta_hat = self.eta_hat + self.T * v_hat
        return tau


@dataclass(frozen=True)
class ShiftedOptions:
    a: float = 0.0
    b: float = 0.0


class ShiftedPD(_HoldPD):
    name = "shifted_pd"
    options_class = ShiftedOptions

    def __init__(self, **options) -> None:
        self.options = ShiftedOptions(**options)

    def step(self, obs) -> np.ndarray:
        offset = shift(self.options.a, self.options.b)
        return self.pd(obs, np.asarray(obs.eta_r, float) + np.array([offset, 0.0, 0.0]))


@dataclass(frozen=True)
class LimitedOptions:
    limit: float = FAILURE_LIMIT
    arm_s: float = 8.0


class LimitedPD(_HoldPD):
    name = "limited_pd"
    options_class = LimitedOptions

    def __init__(self, **options) -> None:
        self.options = LimitedOptions(**options)

    def reset(self, ctx) -> None:
        super().reset(ctx)
        self.gave_up = False

    def step(self, obs) -> np.ndarray:
        tau = self.pd(obs, np.asarray(obs.eta_r, float))
        if obs.t < self.options.arm_s:
            return tau
        if np.any(np.abs(tau) >= self.options.limit):
            self.gave_up = True
        return np.zeros(3) if self.gave_up else tau


class SlowShiftedPD(ShiftedPD):
    """`ShiftedPD` that takes a while to start each run, so a signal lands mid-trial."""

    name = "slow_shifted_pd"

    def reset(self, ctx) -> None:
        import time

        time.sleep(0.1)
        super().reset(ctx)
