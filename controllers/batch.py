"""Batch versions of the built-in laws: B seeds of one cell as (B, 3) arrays.

Each is the same arithmetic as its per-seed original (controllers.tdc, controllers.linear) with
a leading seed axis, in the same order of operations where that is cheap, so a seed's batched
run equals its serial run to rounding (tested to 1e-9). The estimator's batch version is the one
its registry entry declares (`batch_class`, found by `estimator_registry.batch_version`): an
estimator without one makes the law run per seed, and `batch_unsupported` says so.

`BatchMixin` gives a law class `reset_batch` / `step_batch` / `estimate_batch` by delegating to
its `batch_law`. A subclass that overrides any method of the class declaring `batch_law` (a
researcher's variant of the law) is not batched: the runner falls back to per-seed runs.
"""

from __future__ import annotations

import inspect
import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from controllers.base import ControlContext, ObservationBatch
from controllers.batch_estimators import seed_rows
from controllers.estimator_registry import batch_version

__all__ = ["BatchLinearLaw", "BatchMixin", "BatchTDCLaw", "batch_estimator", "seed_rows"]


def batch_estimator(estimator: Any) -> Any | None:
    """The batch version of an estimator object (its registry entry's), or None."""
    return batch_version(estimator)


class _Law:
    """What the two laws share: per-run constants, dead reckoning and the estimate."""

    def __init__(self, options: Any, estimator: Any) -> None:
        self.options = options
        self.est = batch_estimator(estimator)

    def reset(self, ctxs: Sequence[ControlContext]) -> None:
        ctx = ctxs[0]
        b = len(ctxs)
        self.T, self.m_rb = ctx.T, ctx.m_rb
        self.c, self.s = math.cos(ctx.psi_c), math.sin(ctx.psi_c)
        self.J = ctx.rotation()
        self.kp, self.kd = np.asarray(ctx.kp, float), np.asarray(ctx.kd, float)
        self.limit = np.asarray(ctx.tau_max, float)
        self.limited = bool(np.isfinite(self.limit).any())
        self.est.reset(ctxs)
        self.prediction = seed_rows(b)
        self.eta_hat = seed_rows(b)
        self.last_step = seed_rows(b)  # T J v_hat(k-1), for a one-step position fix
        self._estimate = (self.eta_hat, seed_rows(b))

    def position(self, obs: ObservationBatch) -> np.ndarray:
        """This step's position estimate per seed: dead-reckoned, or from the observation's
        fix (as controllers.base.DeadReckoning.correct, per seed)."""
        if obs.eta_fix is None:
            return self.eta_hat
        return obs.eta_fix + self.last_step if obs.eta_fix_age == 1 else obs.eta_fix

    def estimate(self) -> tuple[np.ndarray, np.ndarray]:
        return self._estimate

    def _observe(self, tau: np.ndarray) -> None:
        """The applied command, for an estimator that forecasts through a model."""
        observe = getattr(self.est, "observe_command", None)
        if observe is not None:
            observe(tau)

    def _rotate(self, v: np.ndarray) -> np.ndarray:
        """J v per seed, in the scalar order of the fast TDC path (J = I: v itself, which is
        what that order gives for finite numbers)."""
        c, s = self.c, self.s
        if c == 1.0 and s == 0.0:
            return v
        out = np.empty_like(v)
        out[:, 0] = c * v[:, 0] - s * v[:, 1]
        out[:, 1] = s * v[:, 0] + c * v[:, 1]
        out[:, 2] = v[:, 2]
        return out

    def _rotate_back(self, x: np.ndarray) -> np.ndarray:
        """J^T x per seed (J = I: x itself, exact for finite numbers)."""
        c, s = self.c, self.s
        if c == 1.0 and s == 0.0:
            return x
        out = np.empty_like(x)
        out[:, 0] = c * x[:, 0] + s * x[:, 1]
        out[:, 1] = c * x[:, 1] - s * x[:, 0]
        out[:, 2] = x[:, 2]
        return out


class BatchTDCLaw(_Law):
    """Eq. (18) + estimator for B seeds (TDCController's fast path, per seed); the law's
    arithmetic is compiled (controllers.tdc_batch_kernel), element for element the numpy form's."""

    def reset(self, ctxs: Sequence[ControlContext]) -> None:
        super().reset(ctxs)
        b = len(ctxs)
        self.acceleration = self.options.reading == "acceleration"
        self.gain = self.m_rb / self.T
        self.tau_prev = seed_rows(b)
        self.v_prev = seed_rows(b)
        from controllers.tdc_batch_kernel import constants, step  # numba: with the first batch

        self._kernel = step
        self._axes, self._scalars = constants(
            self.kp, self.kd, self.limit, self.c, self.s, self.T, self.gain, self.limited,
            not self.acceleration,
        )  # fmt: skip

    def step(self, obs: ObservationBatch) -> np.ndarray:
        v = self.est.update(obs.z, self.prediction, obs.oracle_v_prev)
        p = self.position(obs)
        # tau, u, T J v and the dead-reckoned position: fresh (B, 3) rows, stored axis-major
        rows = np.empty((4, 3, len(v))).transpose(0, 2, 1)
        tau, u, last_step, eta_hat = rows[0], rows[1], rows[2], rows[3]
        self._kernel(
            v, p, obs.eta_r, obs.v_r, obs.a_r, obs.v_r_next, self._axes, self._scalars,
            self.tau_prev, self.v_prev, tau, u, last_step, eta_hat,
        )  # fmt: skip
        self._estimate = (p, v)
        self.last_step, self.eta_hat = last_step, eta_hat
        self.tau_prev, self.v_prev, self.prediction = tau, v, u
        self._observe(tau)
        return tau


class BatchLinearLaw(_Law):
    """LinearController for B seeds: PD (or M_RB computed torque) on the dead-reckoned error."""

    def step(self, obs: ObservationBatch) -> np.ndarray:
        v = self.est.update(obs.z, self.prediction, obs.oracle_v_prev)
        p = self.position(obs)
        e = obs.eta_r - p
        jv = self._rotate(v)
        d = obs.v_r - jv
        if self.options.form == "pd":
            tau = self._rotate_back(self.kp * e + self.kd * d)
        else:
            tau = self.m_rb * self._rotate_back(obs.a_r + self.kp * e + self.kd * d)
        tau = np.clip(tau, -self.limit, self.limit)
        self.prediction = v + self.T * tau / self.m_rb
        self._estimate = (p, v)
        self.last_step = self.T * jv
        self.eta_hat = p + self.last_step
        self._observe(tau)
        return tau


class BatchMixin:
    """reset_batch / step_batch / estimate_batch for a law class that names its `batch_law`."""

    batch_law: type[_Law]

    def batch_supported(self) -> bool:
        """True for the law itself with an estimator that has a batch version."""
        return not self.batch_unsupported()

    def batch_unsupported(self) -> str:
        """Why this controller runs per seed ('' when it batches): a subclass that overrides
        any of the law's methods (its batch would not be its law), or an estimator without a
        batch version."""
        cls = type(self)
        owner = next(c for c in cls.__mro__ if "batch_law" in vars(c))
        for name, member in vars(owner).items():
            if inspect.isfunction(member) and getattr(cls, name, None) is not member:
                return f"{cls.__name__} overrides {owner.__name__}.{name}"
        estimator = getattr(self, "estimator", None)
        if batch_estimator(estimator) is None:
            name = getattr(estimator, "name", type(estimator).__name__)
            return f"estimator {name} has no batch version"
        return ""

    def reset_batch(self, ctxs: Sequence[ControlContext]) -> None:
        law = self.batch_law(self.options, self.estimator)  # type: ignore[attr-defined]
        if law.est is None:
            raise TypeError(self.batch_unsupported())
        law.reset(ctxs)
        self._batch = law

    def step_batch(self, obs: ObservationBatch) -> np.ndarray:
        return self._batch.step(obs)

    def estimate_batch(self) -> tuple[np.ndarray, np.ndarray]:
        return self._batch.estimate()
