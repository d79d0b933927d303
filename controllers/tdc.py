"""The discrete time-delay controller, eq. (18), with any velocity estimator.

  tau(k) = tau(k-1) + (M_RB / T) (u(k) - 2 v_hat(k) + v_hat(k-1)),
  u(k)   = the desired velocity for step k+1 (eq. 15).

Readings of eq. (15) (option `reading`):
  - "acceleration" (default): u(k) = v_hat(k) + T J^T (a_r(k) + Kp e(k) + Kd e_dot(k)), so that
    eq. (18) is the classic discrete TDC tau(k) = tau(k-1) + M_RB (a_des(k) - dv_hat(k)/T).
  - "literal": u(k) = J^T (v_r(k+1) + Kp e(k) + Kd e_dot(k)): a velocity-level law as printed
    (eta_r(k+1) read as the reference *rate* at k+1). Its loop is v(k+1) ~ u(k), so the velocity
    error is multiplied by -Kd each step: unstable for Kd = 37. Kept for the report.
e = eta_r - eta_hat (dead-reckoned, or from a position fix: controllers.base.DeadReckoning),
e_dot = v_r - J v_hat; earth frame, J = J(psi_c).
Only M_RB is used: the TDE term tau(k-1) - M_RB dv/T absorbs added mass, drag and buoyancy.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, ClassVar, Literal

import numpy as np

from controllers.base import ControlContext, DeadReckoning, Observation, position_from_fix
from controllers.batch import BatchMixin, BatchTDCLaw
from controllers.estimator_registry import (
    check_estimator,
    float_update,
    gain_row_of,
    with_estimator,
)

# the old flat names of estimator options, kept as deprecated aliases of estimator_options.NAME
ESTIMATOR_ALIASES = ("n_ensemble", "forecast")
# the law's own option that is also its estimator's default of the same name
LENT = ("implementation",)
# the value's name before (controllers.renamed): it hid that the numbers change
RENAMED_VALUES = {"implementation": {"sufficient": "drawn_statistics"}}


@dataclass(frozen=True)
class TDCOptions:
    estimator: str = "raw"  # any registered estimator (controllers.estimator_registry)
    # the estimator's own options, checked by its options class (e.g. {"n_ensemble": 50})
    estimator_options: dict[str, Any] = field(default_factory=dict)
    reading: Literal["acceleration", "literal"] = "acceleration"
    # "reference": numpy law + full-ensemble EnKF, literally as written; "fast": plain-float law
    # + the EnKF that exploits gain-only-depends-on-draws (tested equal to 1e-12);
    # "drawn_statistics": the fast law + an EnKF that draws only the statistics it uses (the
    # same distribution, other numbers). The value is also the default `implementation` of an
    # estimator that declares one.
    implementation: Literal["fast", "reference", "drawn_statistics"] = "fast"
    estimator_aliases: ClassVar[tuple[str, ...]] = ESTIMATOR_ALIASES
    renamed_values: ClassVar[dict[str, dict[Any, Any]]] = RENAMED_VALUES

    def validate(self, owner: str) -> None:
        check_estimator(self.estimator, owner)


@dataclass
class _History:
    tau_prev: np.ndarray = field(default_factory=lambda: np.zeros(3))
    v_hat_prev: np.ndarray = field(default_factory=lambda: np.zeros(3))
    prediction: np.ndarray = field(default_factory=lambda: np.zeros(3))


class TDCController(BatchMixin):
    """Eq. (18) fed by an estimator (`raw` = the paper's TDC, `enkf` = the paper's proposal)."""

    name = "tdc"
    batch_law = BatchTDCLaw  # B seeds at once (controllers.batch)
    options_class = TDCOptions
    default_options: dict[str, Any] = {}

    def __init__(self, **options: Any) -> None:
        merged = {**self.default_options, **options}
        owner = f"controller {self.name}"
        self.options, self.estimator = with_estimator(self.options_class, merged, owner, LENT)
        self._update_floats = float_update(self.estimator)
        self.needs_oracle = getattr(self.estimator, "needs_oracle", False)
        self.needs_nominal_model = getattr(self.estimator, "needs_nominal_model", False)
        self.dead_reckoning = DeadReckoning()
        # an estimator that hands its step's gain row to the law (the EnKF): the law and the
        # filter's update run as one compiled step (controllers.tdc_kernel), loaded now, at
        # construction, off the run's reset; the plain-float path stays for every other step
        self._gain_row = gain_row_of(self.estimator)
        self._kernel = None
        # (a subclass that rewrites the plain-float law keeps it: the kernel is this law's)
        law_as_is = type(self)._step_fast is TDCController._step_fast
        if self._gain_row is not None and law_as_is and self.options.implementation != "reference":
            from controllers import tdc_kernel

            tdc_kernel.load()
            self._kernel, self._kernel_views = tdc_kernel.step, tdc_kernel.views

    def reset(self, ctx: ControlContext) -> None:
        self.T = ctx.T
        self.m_rb = ctx.m_rb
        self.kp = np.asarray(ctx.kp, float)
        self.kd = np.asarray(ctx.kd, float)
        self.J = ctx.rotation()
        self.tau_max = np.asarray(ctx.tau_max, float)
        self.estimator.reset(ctx)
        self._observe_command = getattr(self.estimator, "observe_command", None)
        self.dead_reckoning.reset(ctx)
        self.h = _History()
        self._eta_hat = np.zeros(3)
        self._v_hat = np.zeros(3)
        self._fast = self.options.implementation != "reference"
        self._fs = _FloatState.start(ctx, self.options.reading == "acceleration")
        compiled = self._fast and self._fs.acceleration and self._observe_command is None
        self._compiled = compiled and self._kernel is not None
        self._st: np.ndarray | None = None  # the compiled step's state while it holds it

    def step(self, obs: Observation) -> np.ndarray:
        if self._compiled:  # the estimator's update and the law as one compiled call
            z, r, w, a = obs.z, obs.eta_r, obs.v_r, obs.a_r
            nd = np.ndarray  # it takes the runner's arrays as they come
            if z.__class__ is nd and r.__class__ is nd and w.__class__ is nd and a.__class__ is nd:
                got = self._gain_row() if obs.eta_fix is None else None
                if got is not None:  # (the same operations as `_step_fast`, so the same numbers)
                    st = self._st
                    if st is None:
                        st = self._st = self._fs.array()
                        self._views = self._kernel_views(st)
                    self._kernel(z, r, w, a, st, *got)
                    return self._views[0].copy()
        if self._fast:
            return self._step_fast(obs)
        return self._step_reference(obs)

    def _step_reference(self, obs: Observation) -> np.ndarray:
        """Eq. (15) + (18) in numpy, as written (the reference the fast path is tested against)."""
        h = self.h
        v_hat = self.estimator.update(obs.z, h.prediction, obs.oracle_v_prev)
        eta_hat = self.dead_reckoning.correct(obs)
        J = self.J
        e = obs.eta_r - eta_hat
        e_dot = obs.v_r - J @ v_hat
        if self.options.reading == "acceleration":
            u = v_hat + self.T * (J.T @ (obs.a_r + self.kp * e + self.kd * e_dot))
        else:
            u = J.T @ (obs.v_r_next + self.kp * e + self.kd * e_dot)
        tau = h.tau_prev + (self.m_rb / self.T) * (u - 2.0 * v_hat + h.v_hat_prev)
        tau = np.clip(tau, -self.tau_max, self.tau_max)  # the TDE must see the applied command
        self._eta_hat, self._v_hat = eta_hat, v_hat
        self.dead_reckoning.advance(v_hat)
        h.tau_prev, h.v_hat_prev, h.prediction = tau, v_hat, u
        if self._observe_command is not None:
            self._observe_command(tau)
        return tau

    def _step_fast(self, obs: Observation) -> np.ndarray:
        """The same law in plain floats: numpy's per-call cost dominates 3-vectors. Unpacked
        into locals, and the clip written out as the builtins min(max(x, -lim), lim) compare
        (max keeps its first argument unless the second is greater; min unless less), so
        every operation, NaN included, is the reference's in the reference's order."""
        if self._st is not None:  # the compiled step held the state until now
            self._fs.take(self._st)
            self._st = None
        f = self._fs
        v = self._update_floats(obs.z.tolist(), f.prediction, obs.oracle_v_prev)
        v0, v1, v2 = v
        # the run's constants in one unpack: c, s = cos, sin psi_c; g = M_RB / T; limits +-l
        c, s, T, g, kp0, kp1, kp2, kd0, kd1, kd2, n0, n1, n2, l0, l1, l2 = f.constants
        r0, r1, r2 = obs.eta_r.tolist()
        w0, w1, w2 = obs.v_r.tolist()
        p = f.eta_hat if obs.eta_fix is None else position_from_fix(obs, f.last_step)
        p0, p1, p2 = p
        e0, e1, e2 = r0 - p0, r1 - p1, r2 - p2
        jv0, jv1 = c * v0 - s * v1, s * v0 + c * v1  # J v_hat (its third entry is v2)
        d0, d1, d2 = w0 - jv0, w1 - jv1, w2 - v2
        if f.acceleration:
            b0, b1, b2 = obs.a_r.tolist()
            a0 = b0 + kp0 * e0 + kd0 * d0
            a1 = b1 + kp1 * e1 + kd1 * d1
            a2 = b2 + kp2 * e2 + kd2 * d2
            u0, u1, u2 = v0 + T * (c * a0 + s * a1), v1 + T * (c * a1 - s * a0), v2 + T * a2
        else:
            b0, b1, b2 = obs.v_r_next.tolist()
            a0 = b0 + kp0 * e0 + kd0 * d0
            a1 = b1 + kp1 * e1 + kd1 * d1
            a2 = b2 + kp2 * e2 + kd2 * d2
            u0, u1, u2 = c * a0 + s * a1, c * a1 - s * a0, a2
        t0, t1, t2 = f.tau_prev
        q0, q1, q2 = f.v_prev
        x0 = t0 + g * (u0 - 2.0 * v0 + q0)
        x1 = t1 + g * (u1 - 2.0 * v1 + q1)
        x2 = t2 + g * (u2 - 2.0 * v2 + q2)
        x0 = n0 if n0 > x0 else x0
        x1 = n1 if n1 > x1 else x1
        x2 = n2 if n2 > x2 else x2
        tau = [l0 if l0 < x0 else x0, l1 if l1 < x1 else x1, l2 if l2 < x2 else x2]
        f.estimate = (p, v)
        h0, h1, h2 = f.last_step = [T * jv0, T * jv1, T * v2]
        f.eta_hat = [p0 + h0, p1 + h1, p2 + h2]  # dead reckoning
        f.tau_prev, f.v_prev, f.prediction = tau, v, [u0, u1, u2]
        if self._observe_command is not None:
            self._observe_command(np.array(tau))
        return np.array(tau)

    def estimate(self) -> tuple[np.ndarray, np.ndarray]:
        if self._st is not None:  # fresh lists: the caller may keep them
            _, eta_hat, v_hat = self._views
            return eta_hat.tolist(), v_hat.tolist()
        if self._fast:
            return self._fs.estimate
        return self._eta_hat, self._v_hat


@dataclass(slots=True)  # slots: the fast path reads and writes a dozen of these every step
class _FloatState:
    """Everything the fast path carries between steps, as plain floats."""

    # cos psi_c, sin psi_c, T, M_RB / T, Kp (3), Kd (3), -tau_max (3), tau_max (3)
    constants: tuple[float, ...]
    acceleration: bool
    tau_prev: list[float] = field(default_factory=lambda: [0.0, 0.0, 0.0])
    v_prev: list[float] = field(default_factory=lambda: [0.0, 0.0, 0.0])
    prediction: list[float] = field(default_factory=lambda: [0.0, 0.0, 0.0])
    eta_hat: list[float] = field(default_factory=lambda: [0.0, 0.0, 0.0])
    last_step: list[float] = field(default_factory=lambda: [0.0, 0.0, 0.0])  # T J v_hat(k-1)
    estimate: tuple = ((0.0, 0.0, 0.0), (0.0, 0.0, 0.0))

    @classmethod
    def start(cls, ctx: ControlContext, acceleration: bool) -> _FloatState:
        limit = np.asarray(ctx.tau_max, float)
        constants = (
            math.cos(ctx.psi_c), math.sin(ctx.psi_c), ctx.T, ctx.m_rb / ctx.T,
            *np.asarray(ctx.kp, float).tolist(), *np.asarray(ctx.kd, float).tolist(),
            *(-limit).tolist(), *limit.tolist(),
        )  # fmt: skip
        return cls(constants=constants, acceleration=acceleration)

    def array(self) -> np.ndarray:
        """The state as controllers.tdc_kernel lays it out."""
        carried = (self.tau_prev, self.v_prev, self.prediction, self.eta_hat, self.last_step)
        estimate = (0.0, 0.0, 0.0)  # the step's own (written by it)
        return np.array([*self.constants, *(x for p in (*carried, estimate) for x in p)], float)

    def take(self, st: np.ndarray) -> None:
        """The state back from controllers.tdc_kernel's layout (`array`)."""
        carried = st[len(self.constants) :].tolist()
        self.tau_prev, self.v_prev, self.prediction = carried[0:3], carried[3:6], carried[6:9]
        self.eta_hat, self.last_step = carried[9:12], carried[12:15]
