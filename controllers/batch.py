"""Batch versions of the built-in laws and estimators: B seeds of one cell as (B, 3) arrays.

Each is the same arithmetic as its per-seed original (controllers.tdc, controllers.linear,
controllers.estimators, controllers.classic_enkf) with a leading seed axis, in the same order of
operations where that is cheap, so a seed's batched run equals its serial run to rounding
(tested to 1e-9). The EnKF keeps every seed's ensemble in one array but draws it from that
seed's own stream, in the serial order (per step: N process-noise members (N, 3), then N
measurement perturbations (N, 3)); numpy's Generator gives the same numbers whether K steps are
drawn at once or one by one, so only the per-seed sequence matters, not how many steps are drawn
together.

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
from controllers.classic_enkf import ClassicEnKFEstimator, ClassicModel
from controllers.estimators import EnKFEstimator, KalmanEstimator, RawEstimator

# normals held at once by the batched EnKF (B x steps x 2N x 3); 8 M doubles = 64 MB
ENKF_DRAW_BUDGET = 8_000_000


def seed_rows(b: int) -> np.ndarray:
    """A zero (B, 3) array stored axis-major, as the batched runner lays out every (B, 3) array
    (numpy then broadcasts a (3,) constant with its inner loop along the seeds: far cheaper)."""
    return np.zeros((3, b)).T


def _forecast_base(kind: str, prediction, v_prev, oracle_v_prev) -> np.ndarray:
    """The deterministic part of every forecast member, per seed (estimators._forecast_base)."""
    if kind == "tde":
        return prediction
    if kind == "oracle":
        if oracle_v_prev is None:
            raise RuntimeError("forecast='oracle' needs the runner's oracle_v_prev channel")
        return prediction + (oracle_v_prev - v_prev)
    return v_prev + prediction  # "printed"


class BatchRaw:
    """v_hat = z for every seed."""

    def reset(self, ctxs: Sequence[ControlContext]) -> None:
        return None

    def update(self, z: np.ndarray, prediction: np.ndarray, oracle_v_prev=None) -> np.ndarray:
        return z


class BatchKalman:
    """KalmanEstimator per seed: constant gain Q / (Q + R), v_hat(0) = 0."""

    def __init__(self, forecast: str) -> None:
        self.forecast = forecast

    def reset(self, ctxs: Sequence[ControlContext]) -> None:
        q, r = np.asarray(ctxs[0].q, float), np.asarray(ctxs[0].r, float)
        denom = q + r
        self.gain = np.divide(q, denom, out=np.ones(3), where=denom > 0)
        self.v_hat = seed_rows(len(ctxs))
        self.first = True

    def update(self, z: np.ndarray, prediction: np.ndarray, oracle_v_prev=None) -> np.ndarray:
        if self.first:
            self.first = False
            return self.v_hat
        b = _forecast_base(self.forecast, prediction, self.v_hat, oracle_v_prev)
        self.v_hat = b + self.gain * (z - b)
        return self.v_hat


class BatchEnKF:
    """EnKFEstimator ("fast"/"reference": same numbers; "sufficient": same draws) per seed."""

    def __init__(self, n_ensemble: int, forecast: str, implementation: str, block: int) -> None:
        self.n = n_ensemble
        self.forecast = forecast
        self.sufficient = implementation == "sufficient"
        self.block = block  # the sufficient draws depend on it: mirror the serial block

    def reset(self, ctxs: Sequence[ControlContext]) -> None:
        ctx = ctxs[0]
        self.rngs = [c.rng for c in ctxs]
        self.sq = np.sqrt(np.asarray(ctx.q, float))
        self.sr = np.sqrt(np.asarray(ctx.r, float))
        self.R = np.diag(np.asarray(ctx.r, float))
        self.exact_axes = np.flatnonzero((np.asarray(ctx.q) + np.asarray(ctx.r)) == 0)
        b = len(ctxs)
        self.v_hat = seed_rows(b)
        self.first = True
        if self.sufficient:
            self.steps = self.block
        else:
            self.steps = max(1, min(64, ENKF_DRAW_BUDGET // (b * 6 * self.n)))
        self._pos = self.steps
        self._buf: np.ndarray | None = None

    def update(self, z: np.ndarray, prediction: np.ndarray, oracle_v_prev=None) -> np.ndarray:
        if self.first:  # v_hat(0) = 0 is given; the filter starts at k = 1 (draws nothing)
            self.first = False
            return self.v_hat
        b = _forecast_base(self.forecast, prediction, self.v_hat, oracle_v_prev)
        if self._pos == self.steps:
            self._draw()
        i = self._pos
        self._pos += 1
        g = self._gain[i]  # (3, 3, B)
        f = b + self._mean_q[i].T
        inn = (z + self._mean_r[i].T - f).T  # (3, B)
        # gain @ innovation, summed in the serial order (k_i0 i0 + k_i1 i1) + k_i2 i2
        self.v_hat = f + (g[:, 0] * inn[0] + g[:, 1] * inn[1] + g[:, 2] * inn[2]).T
        return self.v_hat

    def _draw(self) -> None:
        """The next `steps` steps of every seed, each from its own stream, then all moments."""
        n, steps = self.n, self.steps
        if self.sufficient:
            means, cov = self._sufficient(steps, n)
        else:
            if self._buf is None:
                self._buf = np.empty((len(self.rngs), steps, 2, n, 3))
            draws = self._buf
            for j, rng in enumerate(self.rngs):
                rng.standard_normal(out=draws[j])
            means = (np.ones((1, n)) @ draws)[..., 0, :] / n  # (B, steps, 2, 3)
            members = draws[:, :, 0]
            mq = means[:, :, 0]
            second = members.transpose(0, 1, 3, 2) @ members
            cov = (second - n * mq[..., :, None] * mq[..., None, :]) / (n - 1)
        p = cov * np.outer(self.sq, self.sq)
        s = p + self.R
        for i in self.exact_axes:  # a noise-free axis: gain 1, as the serial filter
            p[..., i, i] = 1.0
            s[..., i, i] = 1.0
        gain = p @ np.linalg.inv(s)
        # step-major, seeds last: a step's rows are contiguous (B, 3) / (3, 3, B) blocks
        self._mean_q = np.ascontiguousarray((means[:, :, 0] * self.sq).transpose(1, 2, 0))
        self._mean_r = np.ascontiguousarray((means[:, :, 1] * self.sr).transpose(1, 2, 0))
        self._gain = np.ascontiguousarray(gain.transpose(1, 2, 3, 0))
        self._pos = 0

    def _sufficient(self, steps: int, n: int) -> tuple[np.ndarray, np.ndarray]:
        """EnKFEstimator._sufficient_statistics per seed, from that seed's stream."""
        b = len(self.rngs)
        means = np.empty((b, steps, 2, 3))
        a = np.zeros((b, steps, 3, 3))
        dof = n - 1 - np.arange(3)
        for j, rng in enumerate(self.rngs):
            means[j] = rng.standard_normal((steps, 2, 3)) / np.sqrt(n)
            a[j][:, [0, 1, 2], [0, 1, 2]] = np.sqrt(rng.chisquare(dof, size=(steps, 3)))
            a[j][:, [1, 2, 2], [0, 0, 1]] = rng.standard_normal((steps, 3))
        return means, a @ a.transpose(0, 1, 3, 2) / (n - 1)


class BatchClassicEnKF:
    """ClassicEnKFEstimator per seed: every seed's ensemble in one (B, N, 3) array, each seed's
    draws from its own stream in the serial order, stepped by the serial filter's own compiled
    step (`classic_enkf_kernel`), so each seed's numbers are its serial run's bit for bit."""

    def __init__(self, n_ensemble: int, q_scale: float) -> None:
        self.n = n_ensemble
        self.q_scale = q_scale

    def reset(self, ctxs: Sequence[ControlContext]) -> None:
        # one scenario per batch: the same nominal model and noise for every seed
        self.model = ClassicModel.from_context(ctxs[0], self.q_scale)
        self.rngs = [c.rng for c in ctxs]
        b = len(ctxs)
        self.members = np.zeros((b, self.n, 3))
        self.tau_prev = np.zeros((b, 3))
        self.v_hat = seed_rows(b)
        self.first = True
        self.steps = max(1, min(64, ENKF_DRAW_BUDGET // (b * 6 * self.n)))
        self._pos = self.steps
        self._buf: np.ndarray | None = None

    def observe_command(self, tau: np.ndarray) -> None:
        self.tau_prev = np.array(tau, dtype=float, order="C")

    def update(self, z: np.ndarray, prediction: np.ndarray, oracle_v_prev=None) -> np.ndarray:
        if self.first:
            self.first = False
            return self.v_hat
        if self._pos == self.steps:
            self._draw()
        step = self._buf[self._pos]  # (2, B, N, 3): this step's draws of every seed
        self._pos += 1
        z_rows = np.ascontiguousarray(z, float)
        self.v_hat = self.model.step(self.members, self.tau_prev, step[0], step[1], z_rows)
        return self.v_hat

    def _draw(self) -> None:
        """The next `steps` steps of every seed, from its own stream, scaled as the serial;
        stored step-major (steps, 2, B, N, 3) so that a step's draws are contiguous."""
        b, n = len(self.rngs), self.n
        draws = np.empty((b, self.steps, 2, n, 3))
        for j, rng in enumerate(self.rngs):
            rng.standard_normal(out=draws[j])
        draws[:, :, 0] *= self.model.sq
        draws[:, :, 1] *= self.model.sr
        if self._buf is None:
            self._buf = np.empty((self.steps, 2, b, n, 3))
        self._buf[...] = draws.transpose(1, 2, 0, 3, 4)
        self._pos = 0


def batch_estimator(estimator: Any) -> Any | None:
    """The batch version of a built-in estimator object, or None if there is none."""
    kind = type(estimator)
    if kind is RawEstimator:
        return BatchRaw()
    if kind is KalmanEstimator:
        return BatchKalman(estimator.forecast)
    if kind is EnKFEstimator and not estimator.record_gains:
        o = estimator.options
        return BatchEnKF(o.n_ensemble, o.forecast, o.implementation, o.block)
    if kind is ClassicEnKFEstimator:
        o = estimator.options
        return BatchClassicEnKF(o.n_ensemble, o.q_scale)
    return None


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
        self._estimate = (self.eta_hat, seed_rows(b))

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
    """Eq. (18) + estimator for B seeds (TDCController's fast path, per seed)."""

    def reset(self, ctxs: Sequence[ControlContext]) -> None:
        super().reset(ctxs)
        b = len(ctxs)
        self.acceleration = self.options.reading == "acceleration"
        self.gain = self.m_rb / self.T
        self.tau_prev = seed_rows(b)
        self.v_prev = seed_rows(b)

    def step(self, obs: ObservationBatch) -> np.ndarray:
        v = self.est.update(obs.z, self.prediction, obs.oracle_v_prev)
        p = self.eta_hat
        e = obs.eta_r - p
        jv = self._rotate(v)
        d = obs.v_r - jv
        c, s, T = self.c, self.s, self.T
        if self.acceleration and c == 1.0 and s == 0.0:
            u = v + T * (obs.a_r + self.kp * e + self.kd * d)
        elif self.acceleration:
            a = obs.a_r + self.kp * e + self.kd * d
            u = np.empty_like(v)
            u[:, 0] = v[:, 0] + T * (c * a[:, 0] + s * a[:, 1])
            u[:, 1] = v[:, 1] + T * (c * a[:, 1] - s * a[:, 0])
            u[:, 2] = v[:, 2] + T * a[:, 2]
        else:
            a = obs.v_r_next + self.kp * e + self.kd * d
            u = np.empty_like(v)
            u[:, 0] = c * a[:, 0] + s * a[:, 1]
            u[:, 1] = c * a[:, 1] - s * a[:, 0]
            u[:, 2] = a[:, 2]
        tau = self.tau_prev + self.gain * (u - 2.0 * v + self.v_prev)
        if self.limited:  # min(max(x, -inf), inf) is x: skipped without a limit
            tau = np.minimum(np.maximum(tau, -self.limit), self.limit)
        self._estimate = (p, v)
        self.eta_hat = p + T * jv  # dead reckoning
        self.tau_prev, self.v_prev, self.prediction = tau, v, u
        self._observe(tau)
        return tau


class BatchLinearLaw(_Law):
    """LinearController for B seeds: PD (or M_RB computed torque) on the dead-reckoned error."""

    def step(self, obs: ObservationBatch) -> np.ndarray:
        v = self.est.update(obs.z, self.prediction, obs.oracle_v_prev)
        p = self.eta_hat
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
        self.eta_hat = p + self.T * jv
        self._observe(tau)
        return tau


class BatchMixin:
    """reset_batch / step_batch / estimate_batch for a law class that names its `batch_law`."""

    batch_law: type[_Law]

    def batch_supported(self) -> bool:
        """True for the built-in law itself with a built-in estimator; False for a subclass
        that overrides any of the law's methods (its batch would not be its law)."""
        cls = type(self)
        owner = next(c for c in cls.__mro__ if "batch_law" in vars(c))
        for name, member in vars(owner).items():
            if inspect.isfunction(member) and getattr(cls, name, None) is not member:
                return False
        return batch_estimator(getattr(self, "estimator", None)) is not None

    def reset_batch(self, ctxs: Sequence[ControlContext]) -> None:
        law = self.batch_law(self.options, self.estimator)  # type: ignore[attr-defined]
        if law.est is None:
            raise TypeError(f"{type(self.estimator).__name__} has no batch version")  # type: ignore[attr-defined]
        law.reset(ctxs)
        self._batch = law

    def step_batch(self, obs: ObservationBatch) -> np.ndarray:
        return self._batch.step(obs)

    def estimate_batch(self) -> tuple[np.ndarray, np.ndarray]:
        return self._batch.estimate()
