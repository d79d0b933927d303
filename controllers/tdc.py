"""The discrete time-delay controller, eq. (18), with any velocity estimator.

  tau(k) = tau(k-1) + (M_RB / T) (u(k) - 2 v_hat(k) + v_hat(k-1)),
  u(k)   = the desired velocity for step k+1 (eq. 15).

Readings of eq. (15) (option `reading`):
  - "acceleration" (default): u(k) = v_hat(k) + T J^T (a_r(k) + Kp e(k) + Kd e_dot(k)), so that
    eq. (18) is the classic discrete TDC tau(k) = tau(k-1) + M_RB (a_des(k) - dv_hat(k)/T).
  - "literal": u(k) = J^T (v_r(k+1) + Kp e(k) + Kd e_dot(k)): a velocity-level law as printed
    (eta_r(k+1) read as the reference *rate* at k+1). Its loop is v(k+1) ~ u(k), so the velocity
    error is multiplied by -Kd each step: unstable for Kd = 37. Kept for the report.
e = eta_r - eta_hat (dead-reckoned position), e_dot = v_r - J v_hat; earth frame, J = J(psi_c).
Only M_RB is used: the TDE term tau(k-1) - M_RB dv/T absorbs added mass, drag and buoyancy.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np

from controllers.base import (
    ControlContext,
    ControllerError,
    DeadReckoning,
    Observation,
    make_options,
)
from controllers.estimators import make_estimator


@dataclass(frozen=True)
class TDCOptions:
    estimator: Literal["raw", "enkf", "kf", "enkf_classic"] = "raw"
    reading: Literal["acceleration", "literal"] = "acceleration"
    n_ensemble: int = 100  # EnKF only
    forecast: Literal["tde", "oracle", "printed"] = "tde"  # EnKF / KF only
    enkf_implementation: Literal["fast", "reference"] = "fast"


def estimator_from_options(opts: Any, owner: str):
    """The estimator an options object asks for (shared by every law that carries one)."""
    try:
        if opts.estimator == "raw":
            return make_estimator("raw")
        if opts.estimator == "kf":
            return make_estimator("kf", forecast=opts.forecast)
        if opts.estimator == "enkf_classic":
            return make_estimator("enkf_classic", n_ensemble=opts.n_ensemble)
        return make_estimator(
            "enkf",
            n_ensemble=opts.n_ensemble,
            forecast=opts.forecast,
            implementation=opts.enkf_implementation,
        )
    except (ValueError, ControllerError) as exc:
        raise ControllerError(f"{owner}: {exc}") from None


@dataclass
class _History:
    tau_prev: np.ndarray = field(default_factory=lambda: np.zeros(3))
    v_hat_prev: np.ndarray = field(default_factory=lambda: np.zeros(3))
    prediction: np.ndarray = field(default_factory=lambda: np.zeros(3))


class TDCController:
    """Eq. (18) fed by an estimator (`raw` = the paper's TDC, `enkf` = the paper's proposal)."""

    name = "tdc"
    options_class = TDCOptions
    default_options: dict[str, Any] = {}

    def __init__(self, **options: Any) -> None:
        merged = {**self.default_options, **options}
        self.options = make_options(self.options_class, merged, f"controller {self.name}")
        self.estimator = estimator_from_options(self.options, f"controller {self.name}")
        self.needs_oracle = getattr(self.estimator, "needs_oracle", False)
        self.needs_nominal_model = getattr(self.estimator, "needs_nominal_model", False)
        self.dead_reckoning = DeadReckoning()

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

    def step(self, obs: Observation) -> np.ndarray:
        h = self.h
        v_hat = self.estimator.update(obs.z, h.prediction, obs.oracle_v_prev)
        eta_hat = self.dead_reckoning.eta_hat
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

    def estimate(self) -> tuple[np.ndarray, np.ndarray]:
        return self._eta_hat, self._v_hat
