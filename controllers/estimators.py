"""Velocity estimators that pair with any control law: raw measurement, the paper's modified
EnKF (section 3.3), and the exact Kalman filter the EnKF approximates.

The paper's forecast (eq. 44-45) does not propagate the previous posterior ensemble: every
member starts from one deterministic prediction plus a process-noise draw. Which prediction is
the choice `forecast`:
  - "tde" (default, realizable): member i = u(k-1) + noise_i, where u(k-1) is the law's own
    desired velocity for step k (the TDE's prediction: with H_hat = H, v(k) = u(k-1)).
  - "oracle": eq. (41) taken literally: u(k-1) + (v(k-1) - v_hat(k-1)) + noise_i with the
    simulator's *true* v(k-1), handed over by the runner through `oracle_v_prev`. No real
    vehicle has it; results that use it are labelled.
  - "printed": eq. (45) as printed, v_hat(k-1) + u(k-1) + noise_i. It counts the velocity twice
    and diverges; kept so the report can show it.
With this forecast the spread is exactly the process noise, so P^- is the sample covariance of
the draws and the gain K = P^-(P^- + R)^-1 depends only on them. The exact Kalman filter on the
same model has P^- = Q and the constant gain K = Q (Q + R)^-1.

Random draws: per step the EnKF draws its N process-noise members (N, 3), then its N
measurement perturbations (N, 3), from the controller's own stream, in that order. The fast
path draws the same numbers in the same order, but ahead of time: each step draws the normals of
one step `gain_steps` steps later, and every `gain_steps` steps the moments and gains of the
next `gain_steps` steps are computed at once, stacked. Drawing one step per step keeps every
step equally long (drawing a whole block of steps at once made one step in a block far longer
than the others); computing the gains stacked keeps numpy's per-call cost off the other steps.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, ClassVar, Literal

import numpy as np

from controllers.base import ControlContext, make_options, require
from controllers.batch_estimators import BatchEnKF, BatchRaw
from controllers.forecast import ForecastKind, base_floats, forecast_base
from controllers.kalman import KalmanEstimator, KalmanOptions  # noqa: F401 - its old place


@dataclass(frozen=True)
class RawOptions:
    """The raw measurement takes no options."""


class RawEstimator:
    """v_hat(k) = z(k): the measurement as it comes (what the paper's TDC is fed)."""

    name = "raw"
    options_class = RawOptions
    options = RawOptions()
    batch_class = BatchRaw
    description = "the measurement as it comes, v_hat = z (the paper's TDC)"
    needs_oracle = False

    def reset(self, ctx: ControlContext) -> None:
        return None

    def update(self, z, prediction, oracle_v_prev=None) -> np.ndarray:
        return z

    def update_floats(self, z: list[float], prediction, oracle_v_prev=None) -> list[float]:
        return z


@dataclass(frozen=True)
class EnKFOptions:
    n_ensemble: int = 100
    forecast: ForecastKind = "tde"
    implementation: Literal["fast", "reference", "drawn_statistics"] = "fast"
    # fast: steps whose moments and gains are computed stacked, in one call (the numbers do not
    # depend on it; a few dozen keep that step short while numpy's per-call cost is amortized)
    gain_steps: int = 64
    # drawn_statistics: steps of statistics drawn at once (its numbers depend on it)
    block: int = 128
    # the names before: `batch` also meant seeds stepped together; "sufficient" hid that the
    # numbers change (the same distribution, other draws)
    renamed_options: ClassVar[dict[str, str]] = {"batch": "gain_steps"}
    renamed_values: ClassVar[dict[str, dict[Any, Any]]] = {
        "implementation": {"sufficient": "drawn_statistics"}
    }

    def validate(self, owner: str) -> None:
        require(2 <= self.n_ensemble <= 100_000, owner, "n_ensemble", self.n_ensemble, "2..100000")
        require(1 <= self.gain_steps <= 100_000, owner, "gain_steps", self.gain_steps, "1..100000")
        require(1 <= self.block <= 100_000, owner, "block", self.block, "1..100000")


class EnKFEstimator:
    """The paper's modified EnKF with perturbed observations and H_o = I.

    `implementation="reference"` builds the full ensemble each step, literally as section 3.3
    writes it; `"fast"` uses that the gain depends only on the draws (the same draws, the same
    numbers to 1e-12); `"drawn_statistics"` draws only the statistics the filter uses (the same
    distribution but other numbers, cost independent of N; see `_drawn_statistics`).
    """

    name = "enkf"
    options_class = EnKFOptions
    batch_class = BatchEnKF
    description = "the paper's modified EnKF (section 3.3): members from one prediction"

    def __init__(self, **options) -> None:
        self.options: EnKFOptions = make_options(EnKFOptions, options, "estimator enkf")
        self.needs_oracle = self.options.forecast == "oracle"
        self.gains: list[np.ndarray] = []  # gain per step, kept only when record_gains is set
        self.record_gains = False
        if self.options.implementation == "fast":  # numba: at construction, off the CLI's
            from controllers.enkf_kernel import load  # start-up and out of the run's reset

            load()

    @property
    def batchable(self) -> bool:
        """The batch version keeps no gains: a filter recording them runs per seed."""
        return not self._record_gains

    def reset(self, ctx: ControlContext) -> None:
        self.rng = ctx.rng
        self.sq = np.sqrt(np.asarray(ctx.q, float))
        self.sr = np.sqrt(np.asarray(ctx.r, float))
        self.R = np.diag(np.asarray(ctx.r, float))
        self._sq_outer = np.outer(self.sq, self.sq)  # P^- = S C S, S = diag(sqrt(Q))
        # an axis with Q = R = 0 is noise-free: trust the (exact) measurement, gain 1, as the KF
        self.exact_axes = np.flatnonzero((np.asarray(ctx.q) + np.asarray(ctx.r)) == 0)
        self.v_hat = np.zeros(3)  # step 1 of the algorithm: v_hat(0) = 0
        self.first = True
        self.gains = []
        self._block: tuple[np.ndarray, ...] | None = None
        self._rows: list[list[float]] | None = []  # per step: mean_q, mean_r, gain (row-major)
        self._stack = np.empty((0, 15))  # the same rows as an array (`gain_row`)
        self._n_rows = 0
        self._pos = 0
        self._ahead: np.ndarray | None = None  # normals of the next stack, (gain_steps, 2, N, 3)
        self._spare: np.ndarray | None = None  # the buffer the current stack was computed from
        # the rows of `_ahead` and `_spare` as views made once (indexing per step costs a view)
        self._ahead_steps: list[np.ndarray] | None = None
        self._spare_steps: list[np.ndarray] | None = None
        self._draw = self.rng.standard_normal
        self._tde = self.options.forecast == "tde"  # the common case of the plain-float step
        self._reference = self.options.implementation == "reference"
        self._fast = self.options.implementation == "fast"
        self._plain_end = self._row_end = 0  # the first step decides (`_plain_until`)
        if self.options.implementation == "fast":
            self._next_block()  # the first stack's draws now: no step pays for a whole stack

    def __getstate__(self) -> dict:
        """Without the row views and the bound draw: a copy or a pickle rebuilds them from
        the buffers it copied, so a copied filter draws into its own buffers."""
        state = self.__dict__.copy()
        for key in ("_ahead_steps", "_spare_steps", "_draw"):
            state.pop(key, None)
        return state

    def __setstate__(self, state: dict) -> None:
        self.__dict__.update(state)
        if "rng" in state:
            self._draw = self.rng.standard_normal
            ahead, spare = state.get("_ahead"), state.get("_spare")
            self._ahead_steps = None if ahead is None else list(ahead)
            self._spare_steps = None if spare is None else list(spare)

    def update(self, z, prediction, oracle_v_prev=None) -> np.ndarray:
        if self.first:  # v_hat(0) = 0 is given; the filter starts at k = 1
            self.first = False
            return self.v_hat
        v_prev = np.asarray(self.v_hat, float)
        base = forecast_base(self.options.forecast, prediction, v_prev, oracle_v_prev)
        if self.options.implementation == "reference":
            v_hat, gain = self._update_reference(z, base)
        else:
            v_hat, gain = self._update_fast(z, base)
        if self._record_gains:
            self.gains.append(gain)
        self.v_hat = v_hat
        return v_hat

    def update_floats(self, z: list[float], prediction: list[float], oracle_v_prev=None):
        """The fast path in plain floats: same draws, same gain, same answer as `update`."""
        i = self._pos
        if i < self._plain_end:  # the common case (see `_plain_until`): nothing to decide
            self._pos = i + 1
            self._draw(out=self._ahead_steps[i])  # in stream order: the next stack's row i
            q0, q1, q2, r0, r1, r2, k00, k01, k02, k10, k11, k12, k20, k21, k22 = self._rows[i]
            b0, b1, b2 = prediction
            z0, z1, z2 = z
            f0, f1, f2 = b0 + q0, b1 + q1, b2 + q2
            i0, i1, i2 = z0 + r0 - f0, z1 + r1 - f1, z2 + r2 - f2
            v = [
                f0 + (k00 * i0 + k01 * i1 + k02 * i2),
                f1 + (k10 * i0 + k11 * i1 + k12 * i2),
                f2 + (k20 * i0 + k21 * i1 + k22 * i2),
            ]
            self.v_hat = v
            return v
        v = self._update_floats_general(z, prediction, oracle_v_prev)
        self._plain_end = self._plain_until()
        return v

    @property
    def record_gains(self) -> bool:
        return self._record_gains

    @record_gains.setter
    def record_gains(self, value: bool) -> None:
        self._record_gains = value
        self._plain_end = self._row_end = 0  # the next step decides again

    def _plain_until(self) -> int:
        """The row up to which a step is the common case: after the first step of the fast
        implementation, the `tde` forecast, no gains recorded, within the current stack (the
        next stack's normals drawn one per step into `_ahead_steps`); 0 when never."""
        plain = self._fast and self._tde and not self.first and not self._record_gains
        if not plain:
            return 0
        self._row_list()
        return self._n_rows

    def _row_list(self) -> list[list[float]]:
        """The current stack's rows as plain floats, made when a step first needs them: a law
        that applies the update compiled (`gain_row`) reads the array and never pays for it."""
        if self._rows is None:
            self._rows = self._stack.tolist()
        return self._rows

    def gain_row(self) -> tuple[np.ndarray, int] | None:
        """This step for a law that applies the update itself, compiled (controllers.tdc_kernel):
        (rows, i) with row i = this step's mean_q, mean_r and gain (row-major), i = -1 on the
        first step (v_hat(0) = 0), after the same draws as `update_floats`; None when the step is
        not the common case (the fast implementation, the `tde` forecast, no gains recorded),
        and then nothing is drawn. The law computes v_hat = f + K (z + mean_r - f), f =
        prediction + mean_q, as `update_floats` does, and keeps it: with the `tde` forecast the
        filter never reads its previous estimate."""
        i = self._pos
        if i < self._row_end:  # the common case (see `_plain_until`): nothing to decide
            self._pos = i + 1
            self._draw(out=self._ahead_steps[i])  # in stream order: the next stack's row i
            return self._stack, i
        if not (self._fast and self._tde) or self._record_gains:
            return None
        if self.first:
            self.first = False
            return self._stack, -1
        i = self._next_index()
        self._row_end = self._n_rows
        return self._stack, i

    def _update_floats_general(self, z, prediction, oracle_v_prev) -> list[float]:
        if self.first or self._reference:
            return self._update_floats_first_or_reference(z, prediction, oracle_v_prev)
        if self._tde:
            b = prediction
        else:
            prev = self.v_hat if isinstance(self.v_hat, list) else self.v_hat.tolist()
            b = base_floats(self.options.forecast, prediction, prev, oracle_v_prev)
        i = self._next_index()
        # this step's mean draws and gain, row-major
        row = self._row_list()[i]
        q0, q1, q2, r0, r1, r2, k00, k01, k02, k10, k11, k12, k20, k21, k22 = row
        f0, f1, f2 = b[0] + q0, b[1] + q1, b[2] + q2
        i0, i1, i2 = z[0] + r0 - f0, z[1] + r1 - f1, z[2] + r2 - f2
        v = [
            f0 + (k00 * i0 + k01 * i1 + k02 * i2),
            f1 + (k10 * i0 + k11 * i1 + k12 * i2),
            f2 + (k20 * i0 + k21 * i1 + k22 * i2),
        ]
        if self._record_gains:
            self.gains.append(self._block[2][i])
        self.v_hat = v
        return v

    def _update_floats_first_or_reference(self, z, prediction, oracle_v_prev) -> list[float]:
        if self.options.implementation == "reference":
            out = self.update(np.asarray(z), np.asarray(prediction), oracle_v_prev)
            return out.tolist()
        self.first = False
        return [0.0, 0.0, 0.0]

    def _update_reference(self, z: np.ndarray, base: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        n = self.options.n_ensemble
        members = base + self.rng.standard_normal((n, 3)) * self.sq  # eq. (44)-(45)
        mean = members.mean(axis=0)
        dev = members - mean
        p_minus = dev.T @ dev / (n - 1)
        observations = z + self.rng.standard_normal((n, 3)) * self.sr  # eq. (46)
        gain = self._gain(p_minus)
        analysed = members + (observations - members) @ gain.T
        return analysed.mean(axis=0), gain  # eq. (47), the mean

    def _gain(self, p_minus: np.ndarray) -> np.ndarray:
        """K = P^- (P^- + R)^-1 (for one (3, 3) or a stack (b, 3, 3)), gain 1 on noise-free axes."""
        if not len(self.exact_axes):  # the usual case: nothing to overwrite, no copy
            return p_minus @ np.linalg.inv(p_minus + self.R)
        p = p_minus.copy()
        s = p + self.R
        for i in self.exact_axes:
            p[..., i, i] = 1.0
            s[..., i, i] = 1.0
        return p @ np.linalg.inv(s)

    def _update_fast(self, z: np.ndarray, base: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        i = self._next_index()
        mean_q, mean_r, gain = self._block[0][i], self._block[1][i], self._block[2][i]
        forecast_mean = base + mean_q
        return forecast_mean + gain @ (z + mean_r - forecast_mean), gain

    def _next_index(self) -> int:
        """This step's row in the current stack; draws one step of the next stack's normals."""
        if self._pos == self._n_rows:
            self._next_block()
        i = self._pos
        self._pos += 1
        if self._ahead_steps is not None:  # in stream order: this fills the next stack's row i
            self._draw(out=self._ahead_steps[i])
        return i

    def _next_block(self) -> None:
        """Moments and gains of the next steps (their normals were drawn ahead, one per step)."""
        n = self.options.n_ensemble
        if self.options.implementation == "drawn_statistics":
            means, cov = self._drawn_statistics(self.options.block, n)
            mean_q, mean_r = means[:, 0] * self.sq, means[:, 1] * self.sr
            gain = self._gain(cov * self._sq_outer)
            self._block = (mean_q, mean_r, gain)
            # plain floats, one list per step: a step unpacks its row without a numpy call
            self._stack = np.concatenate([mean_q, mean_r, gain.reshape(-1, 9)], axis=1)
            self._rows, self._n_rows = self._stack.tolist(), len(self._stack)
            self._pos = self._plain_end = self._row_end = 0
            return
        from controllers.enkf_kernel import ROW, stack_rows  # loaded at construction

        b = self.options.gain_steps
        if self._ahead is None:  # the first stack: drawn now, all at once (same order)
            draws = self.rng.standard_normal((b, 2, n, 3))
            self._spare = np.empty_like(draws)
            self._spare_steps, self._ahead_steps = list(self._spare), list(draws)
            self._exact = np.zeros(3, np.bool_)
            self._exact[self.exact_axes] = True
            self._r = np.diag(self.R).copy()
        else:
            draws = self._ahead
        self._ahead, self._spare = self._spare, draws
        self._ahead_steps, self._spare_steps = self._spare_steps, self._ahead_steps
        # compiled: per step the means, the scatter about zero and the gain (enkf_kernel)
        out = np.empty((b, ROW))  # a fresh one: recorded gains are views of it
        stack_rows(draws, self.sq, self.sr, self._r, self._exact, out)
        self._block = (out[:, 0:3], out[:, 3:6], out[:, 6:].reshape(-1, 3, 3))
        # plain floats only when a step reads them (`_row_list`); the stack is never edited
        self._stack, self._rows, self._n_rows = out, None, b
        self._pos = self._plain_end = self._row_end = 0

    def _drawn_statistics(self, b: int, n: int) -> tuple[np.ndarray, np.ndarray]:
        """Draw the filter's only inputs directly, from their exact joint law.

        The mean of N standard normals is N(0, I/N), independent of the sample covariance,
        whose scatter matrix is Wishart(N - 1, I) (Bartlett: A lower-triangular, A_ii^2 ~
        chi^2(N - 1 - i), A_ij ~ N(0, 1), W = A A^T). 12 draws per step instead of 6N: the
        estimator's output has exactly the same distribution, not the same numbers.
        """
        rng = self.rng
        means = rng.standard_normal((b, 2, 3)) / np.sqrt(n)
        a = np.zeros((b, 3, 3))
        a[:, [0, 1, 2], [0, 1, 2]] = np.sqrt(rng.chisquare(n - 1 - np.arange(3), size=(b, 3)))
        a[:, [1, 2, 2], [0, 0, 1]] = rng.standard_normal((b, 3))
        return means, a @ a.transpose(0, 2, 1) / (n - 1)


# Names that moved, kept here for at least one minor release (CHANGELOG.md): old name ->
# (module that holds it now, its name there, the place a plug-in should import it from).
_MOVED = {
    "make_estimator": ("controllers.estimator_registry", "make_estimator", "controllers.api"),
    "ESTIMATORS": ("controllers.estimator_registry", "estimator_names", "controllers.api"),
}


def __getattr__(name: str) -> object:
    """A moved name still works from here, with a DeprecationWarning naming its new place."""
    if name not in _MOVED:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    import importlib
    import warnings

    module, attr, public = _MOVED[name]
    new = "estimator_names()" if name == "ESTIMATORS" else attr
    warnings.warn(
        f"{__name__}.{name} is deprecated: import {new} from {public} instead",
        DeprecationWarning,
        stacklevel=2,
    )
    value = getattr(importlib.import_module(module), attr)
    return value() if name == "ESTIMATORS" else value
