"""The paper's proposal: the TDC law of eq. (18) fed by the modified EnKF (section 3.3).

Also `kf_tde`: the same law fed by the exact Kalman filter of the same forecast model, the
optimal linear estimator the EnKF samples (a baseline beyond the paper).
"""

from __future__ import annotations

from typing import Any

from controllers.tdc import TDCController


class EnKFTDEController(TDCController):
    """EnKF-TDE: eq. (18) + modified EnKF, ensemble N = 100 and the realizable `tde` forecast."""

    name = "enkf_tde"
    default_options: dict[str, Any] = {"estimator": "enkf"}


class KFTDEController(TDCController):
    """KF-TDE: eq. (18) + the exact Kalman filter (constant gain Q / (Q + R))."""

    name = "kf_tde"
    default_options: dict[str, Any] = {"estimator": "kf"}
