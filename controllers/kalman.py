"""The exact Kalman filter of the EnKF's forecast model (controllers.estimators), the
optimal linear estimator the EnKF samples: P^- = Q and the constant gain K = Q (Q + R)^-1."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from controllers.base import ControlContext, make_options
from controllers.batch_estimators import BatchKalman
from controllers.forecast import ForecastKind, base_floats, forecast_base


@dataclass(frozen=True)
class KalmanOptions:
    forecast: ForecastKind = "tde"


class KalmanEstimator:
    """The exact Kalman filter of the same forecast model: P^- = Q, K = Q (Q + R)^-1, constant.

    It is what the EnKF's mean converges to as N grows, at the cost of a few multiplications.
    """

    name = "kf"
    options_class = KalmanOptions
    batch_class = BatchKalman
    description = "the exact Kalman filter of the EnKF's model (constant gain Q / (Q + R))"

    def __init__(self, **options) -> None:
        self.options: KalmanOptions = make_options(KalmanOptions, options, "estimator kf")
        self.forecast = self.options.forecast
        self.needs_oracle = self.forecast == "oracle"

    def reset(self, ctx: ControlContext) -> None:
        q, r = np.asarray(ctx.q, float), np.asarray(ctx.r, float)
        denom = q + r
        self.gain = np.divide(q, denom, out=np.ones(3), where=denom > 0)
        self.gain_floats = self.gain.tolist()
        self.v_hat = np.zeros(3)
        self.first = True

    def update(self, z, prediction, oracle_v_prev=None) -> np.ndarray:
        if self.first:
            self.first = False
            return self.v_hat
        base = forecast_base(self.forecast, prediction, self.v_hat, oracle_v_prev)
        self.v_hat = base + self.gain * (z - base)
        return self.v_hat

    def update_floats(self, z: list[float], prediction: list[float], oracle_v_prev=None):
        if self.first:
            self.first = False
            self.v_hat = [0.0, 0.0, 0.0]
            return self.v_hat
        if self.forecast == "tde":  # the common case, without a call (the MPC's hold steps)
            b0, b1, b2 = prediction
        else:
            b0, b1, b2 = base_floats(self.forecast, prediction, self.v_hat, oracle_v_prev)
        g0, g1, g2 = self.gain_floats
        self.v_hat = [b0 + g0 * (z[0] - b0), b1 + g1 * (z[1] - b1), b2 + g2 * (z[2] - b2)]
        return self.v_hat
