"""Batch versions of the built-in TDE filters: B seeds of one cell as (B, 3) arrays.

Each is the same arithmetic as its per-seed original (controllers.estimators) with a leading
seed axis, in the same order of operations, so a seed's batched run equals its serial run
(tested to 1e-9). The EnKF keeps every seed's ensemble in one array but draws it from that
seed's own stream, in the serial order (per step: N process-noise members (N, 3), then N
measurement perturbations (N, 3)); numpy's Generator gives the same numbers whether K steps are
drawn at once or one by one, so only the per-seed sequence matters.

An estimator names its batch version with `batch_class` (controllers.estimator_registry); the
batch version is built from the estimator's validated options, `batch_class(options)`.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from controllers.base import ControlContext
from controllers.forecast import forecast_base

# normals held at once by a batched ensemble filter (B x steps x 2N x 3); 8 M doubles = 64 MB
ENKF_DRAW_BUDGET = 8_000_000


def seed_rows(b: int) -> np.ndarray:
    """A zero (B, 3) array stored axis-major, as the batched runner lays out every (B, 3) array
    (numpy then broadcasts a (3,) constant with its inner loop along the seeds: far cheaper)."""
    return np.zeros((3, b)).T


def draw_steps(b: int, n: int) -> int:
    """Steps of draws a batched ensemble of B seeds x N members takes at once (within budget)."""
    return max(1, min(64, ENKF_DRAW_BUDGET // (b * 6 * n)))


class BatchRaw:
    """v_hat = z for every seed."""

    def __init__(self, options: Any = None) -> None:
        return None

    def reset(self, ctxs: Sequence[ControlContext]) -> None:
        return None

    def update(self, z: np.ndarray, prediction: np.ndarray, oracle_v_prev=None) -> np.ndarray:
        return z


class BatchKalman:
    """KalmanEstimator per seed: constant gain Q / (Q + R), v_hat(0) = 0."""

    def __init__(self, options: Any) -> None:
        self.forecast = options.forecast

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
        b = forecast_base(self.forecast, prediction, self.v_hat, oracle_v_prev)
        self.v_hat = b + self.gain * (z - b)
        return self.v_hat


class BatchEnKF:
    """EnKFEstimator ("fast"/"reference": same numbers; "drawn_statistics": same draws) per seed."""

    def __init__(self, options: Any) -> None:
        self.n = options.n_ensemble
        self.forecast = options.forecast
        self.drawn_statistics = options.implementation == "drawn_statistics"
        self.block = options.block  # those draws depend on it: mirror the serial block
        if not self.drawn_statistics:  # numba: at construction, out of the run's reset
            from controllers.enkf_kernel import load

            load()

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
        self.steps = self.block if self.drawn_statistics else draw_steps(b, self.n)
        self._pos = self.steps
        self._buf: np.ndarray | None = None

    def update(self, z: np.ndarray, prediction: np.ndarray, oracle_v_prev=None) -> np.ndarray:
        if self.first:  # v_hat(0) = 0 is given; the filter starts at k = 1 (draws nothing)
            self.first = False
            return self.v_hat
        b = forecast_base(self.forecast, prediction, self.v_hat, oracle_v_prev)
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
        if not self.drawn_statistics:
            from controllers.enkf_kernel import ROW, batch_rows  # loaded at construction

            if self._buf is None:
                self._buf = np.empty((len(self.rngs), steps, 2, n, 3))
                self._out = np.empty((steps, ROW, len(self.rngs)))
                self._exact = np.zeros(3, np.bool_)
                self._exact[self.exact_axes] = True
            draws = self._buf
            for j, rng in enumerate(self.rngs):
                rng.standard_normal(out=draws[j])
            # compiled, the serial filter's own step function seed by seed (enkf_kernel)
            out = self._out
            batch_rows(draws, self.sq, self.sr, np.diag(self.R).copy(), self._exact, out)
            self._mean_q, self._mean_r = out[:, 0:3], out[:, 3:6]
            self._gain = out[:, 6:].reshape(steps, 3, 3, -1)
            self._pos = 0
            return
        means, cov = self._drawn_statistics(steps, n)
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

    def _drawn_statistics(self, steps: int, n: int) -> tuple[np.ndarray, np.ndarray]:
        """EnKFEstimator._drawn_statistics per seed, from that seed's stream."""
        b = len(self.rngs)
        means = np.empty((b, steps, 2, 3))
        a = np.zeros((b, steps, 3, 3))
        dof = n - 1 - np.arange(3)
        for j, rng in enumerate(self.rngs):
            means[j] = rng.standard_normal((steps, 2, 3)) / np.sqrt(n)
            a[j][:, [0, 1, 2], [0, 1, 2]] = np.sqrt(rng.chisquare(dof, size=(steps, 3)))
            a[j][:, [1, 2, 2], [0, 0, 1]] = rng.standard_normal((steps, 3))
        return means, a @ a.transpose(0, 1, 3, 2) / (n - 1)
