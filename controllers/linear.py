"""The paper's "conventional linear controller" (section 4.4), which the paper never defines.

Readings (option `form`):
  - "pd" (default): a plain PD in force units, tau = J^T (Kp e + Kd e_dot), with the paper's
    gains. It knows nothing of the vehicle. With whole-run RMS it lands on Table 5
    (x ~1.08 m, y ~9.1 m); the heave error settles at W/Kp_z, which the paper leaves blank.
  - "mrb": eq. (14) without the TDE term, tau = (M_RB / T)(u(k) - v_hat(k)) = M_RB J^T a_des:
    a computed-torque law that knows only M_RB and ignores added mass, drag and buoyancy.
e = eta_r - eta_hat (dead-reckoned), e_dot = v_r - J v_hat; any estimator may feed it.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Literal

import numpy as np

from controllers.base import ControlContext, DeadReckoning, Observation, make_options
from controllers.tdc import estimator_from_options


@dataclass(frozen=True)
class LinearOptions:
    form: Literal["pd", "mrb"] = "pd"
    estimator: Literal["raw", "enkf", "kf", "enkf_classic"] = "raw"
    n_ensemble: int = 100
    forecast: Literal["tde", "oracle", "printed"] = "tde"
    # "reference": numpy law + full-ensemble EnKF, literally as written; "fast": plain-float law
    # + the EnKF that exploits gain-only-depends-on-draws (tested equal to 1e-12); "sufficient":
    # the fast law + an EnKF that draws only its sufficient statistics (same distribution).
    implementation: Literal["fast", "reference", "sufficient"] = "fast"


class LinearController:
    """PD position control without any model or disturbance estimate."""

    name = "linear"
    options_class = LinearOptions

    def __init__(self, **options: Any) -> None:
        self.options = make_options(LinearOptions, options, f"controller {self.name}")
        self.estimator = estimator_from_options(self.options, f"controller {self.name}")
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

    def step(self, obs: Observation) -> np.ndarray:
        v_hat = self.estimator.update(obs.z, self.prediction, obs.oracle_v_prev)
        eta_hat = self.dead_reckoning.eta_hat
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

    def estimate(self) -> tuple[np.ndarray, np.ndarray]:
        return self._eta_hat, self._v_hat
