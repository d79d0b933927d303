"""The deterministic part of the TDE filters' forecast, in one place (see controllers.estimators).

Every member of the paper's modified EnKF, and the mean of its exact Kalman filter, starts from
one prediction; `forecast` says which:
  - "tde": the law's own prediction u(k-1) (realizable);
  - "oracle": eq. (41) literally, u(k-1) + (v(k-1) - v_hat(k-1)) with the simulator's true v(k-1);
  - "printed": eq. (45) as printed, v_hat(k-1) + u(k-1) (counts the velocity twice).
"""

from __future__ import annotations

from typing import Literal

import numpy as np

ForecastKind = Literal["tde", "oracle", "printed"]


def forecast_base(
    kind: str, prediction: np.ndarray, v_hat_prev: np.ndarray, oracle_v_prev: np.ndarray | None
) -> np.ndarray:
    """The forecast's deterministic part, elementwise: for one seed's (3,) vectors or a batch's
    (B, 3) rows alike (the same operations per element, so a seed's numbers do not depend on
    the batch)."""
    if kind == "tde":
        return prediction
    if kind == "oracle":
        if oracle_v_prev is None:
            raise RuntimeError("forecast='oracle' needs the runner's oracle_v_prev channel")
        return prediction + (oracle_v_prev - v_hat_prev)
    return v_hat_prev + prediction  # "printed"


def base_floats(
    kind: str, prediction: list[float], v_hat_prev: list[float], oracle_v_prev
) -> list[float]:
    """`forecast_base` for the plain-float fast paths (the same operations per element)."""
    prev = np.asarray(v_hat_prev, float)
    return forecast_base(kind, np.asarray(prediction, float), prev, oracle_v_prev).tolist()
