"""The paper's "conventional linear controller" (section 4.4), which the paper never defines.

Readings (option `form`):
  - "pd" (default): a plain PD in force units, tau = J^T (Kp e + Kd e_dot), with the paper's
    gains. It knows nothing of the vehicle. With whole-run RMS it lands on Table 5 (our rows:
    reports/tables/table5.md); the heave error settles at W/Kp_z, which the paper leaves blank.
  - "mrb": eq. (14) without the TDE term, tau = (M_RB / T)(u(k) - v_hat(k)) = M_RB J^T a_des:
    a computed-torque law that knows only M_RB and ignores added mass, drag and buoyancy.
e = eta_r - eta_hat (dead-reckoned, or from a position fix), e_dot = v_r - J v_hat; any estimator
may feed it.

Two implementations (option `implementation`), as the TDC: "reference" runs the law on numpy
arrays as written; "fast" and "drawn_statistics" run it on Python floats (numpy's per-call cost
on 3-vectors was most of the step), in numpy's order of operations, tested equal to 1e-12.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, ClassVar, Literal

import numpy as np

from controllers.base import ControlContext, DeadReckoning, Observation, position_from_fix
from controllers.batch import BatchLinearLaw, BatchMixin
from controllers.estimator_registry import check_estimator, float_update, with_estimator
from controllers.tdc import ESTIMATOR_ALIASES, LENT, RENAMED_VALUES


@dataclass(frozen=True)
class LinearOptions:
    form: Literal["pd", "mrb"] = "pd"
    estimator: str = "raw"  # any registered estimator (controllers.estimator_registry)
    # the estimator's own options, checked by its options class (e.g. {"n_ensemble": 50})
    estimator_options: dict[str, Any] = field(default_factory=dict)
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


class LinearController(BatchMixin):
    """PD position control without any model or disturbance estimate."""

    name = "linear"
    batch_law = BatchLinearLaw  # B seeds at once (controllers.batch)
    options_class = LinearOptions

    def __init__(self, **options: Any) -> None:
        owner = f"controller {self.name}"
        self.options, self.estimator = with_estimator(LinearOptions, options, owner, LENT)
        self._update_floats = float_update(self.estimator)
        self.needs_oracle = getattr(self.estimator, "needs_oracle", False)
        self.needs_nominal_model = getattr(self.estimator, "needs_nominal_model", False)
        self.dead_reckoning = DeadReckoning()

    def reset(self, ctx: ControlContext) -> None:
        self.T, self.m_rb = ctx.T, ctx.m_rb
        self.kp, self.kd = np.asarray(ctx.kp, float), np.asarray(ctx.kd, float)
        self.J = ctx.rotation()
        self.tau_max = np.asarray(ctx.tau_max, float)
        self.estimator.reset(ctx)
        self._observe_command = getattr(self.estimator, "observe_command", None)
        self.dead_reckoning.reset(ctx)
        self.prediction = np.zeros(3)
        self._eta_hat = self._v_hat = np.zeros(3)
        # the fast path's state, as plain floats
        self._fast = self.options.implementation != "reference"
        self._pd = self.options.form == "pd"
        self._c, self._s = math.cos(ctx.psi_c), math.sin(ctx.psi_c)
        self._kp, self._kd = self.kp.tolist(), self.kd.tolist()
        self._limit = self.tau_max.tolist()
        self._prediction = [0.0, 0.0, 0.0]
        self._eta = [0.0, 0.0, 0.0]
        self._last_step = [0.0, 0.0, 0.0]  # T J v_hat(k-1)
        self._estimate: tuple = ([0.0, 0.0, 0.0], [0.0, 0.0, 0.0])

    def step(self, obs: Observation) -> np.ndarray:
        if self._fast:
            return self._step_fast(obs)
        return self._step_reference(obs)

    def _step_reference(self, obs: Observation) -> np.ndarray:
        """The law in numpy, as written (the reference the fast path is tested against)."""
        v_hat = self.estimator.update(obs.z, self.prediction, obs.oracle_v_prev)
        eta_hat = self.dead_reckoning.correct(obs)
        e = obs.eta_r - eta_hat
        e_dot = obs.v_r - self.J @ v_hat
        if self.options.form == "pd":
            tau = self.J.T @ (self.kp * e + self.kd * e_dot)
        else:
            tau = self.m_rb * (self.J.T @ (obs.a_r + self.kp * e + self.kd * e_dot))
        tau = np.clip(tau, -self.tau_max, self.tau_max)
        # what the law expects next, knowing only M_RB: v(k+1) = v_hat + T tau / M_RB
        self.prediction = v_hat + self.T * tau / self.m_rb
        self._eta_hat, self._v_hat = eta_hat, v_hat
        self.dead_reckoning.advance(v_hat)
        if self._observe_command is not None:
            self._observe_command(tau)
        return tau

    def _step_fast(self, obs: Observation) -> np.ndarray:
        """The same law in plain floats: numpy's per-call cost dominates 3-vectors."""
        v = self._update_floats(obs.z.tolist(), self._prediction, obs.oracle_v_prev)
        c, s, T = self._c, self._s, self.T
        eta_r, v_r = obs.eta_r.tolist(), obs.v_r.tolist()
        p = self._eta if obs.eta_fix is None else position_from_fix(obs, self._last_step)
        jv0, jv1, jv2 = c * v[0] - s * v[1], s * v[0] + c * v[1], v[2]  # J v_hat
        kp, kd = self._kp, self._kd
        e0, e1, e2 = eta_r[0] - p[0], eta_r[1] - p[1], eta_r[2] - p[2]
        d0, d1, d2 = v_r[0] - jv0, v_r[1] - jv1, v_r[2] - jv2
        if self._pd:  # J^T (Kp e + Kd e_dot)
            a0, a1, a2 = kp[0] * e0 + kd[0] * d0, kp[1] * e1 + kd[1] * d1, kp[2] * e2 + kd[2] * d2
            t = [c * a0 + s * a1, c * a1 - s * a0, a2]
        else:  # M_RB J^T (a_r + Kp e + Kd e_dot), summed in numpy's order
            a_r, mrb = obs.a_r.tolist(), self.m_rb
            a0 = a_r[0] + kp[0] * e0 + kd[0] * d0
            a1 = a_r[1] + kp[1] * e1 + kd[1] * d1
            a2 = a_r[2] + kp[2] * e2 + kd[2] * d2
            t = [mrb * (c * a0 + s * a1), mrb * (c * a1 - s * a0), mrb * a2]
        lim = self._limit
        tau = [min(max(t[i], -lim[i]), lim[i]) for i in range(3)]
        m = self.m_rb  # what the law expects next, knowing only M_RB, as the reference path
        self._prediction = [v[0] + T * tau[0] / m, v[1] + T * tau[1] / m, v[2] + T * tau[2] / m]
        self._estimate = (p, v)
        step = self._last_step = [T * jv0, T * jv1, T * jv2]
        self._eta = [p[0] + step[0], p[1] + step[1], p[2] + step[2]]  # dead reckoning
        if self._observe_command is not None:
            self._observe_command(np.array(tau))
        return np.array(tau)

    def estimate(self) -> tuple[np.ndarray, np.ndarray]:
        if self._fast:
            return self._estimate
        return self._eta_hat, self._v_hat
