"""Holding zero force: the reference every control law must beat.

A study runs it once per scenario as a hidden reference (never a compared controller): a law
whose position error is not clearly below this one's does no useful work in that scenario.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from controllers.base import ControlContext, Observation, ObservationBatch


class ZeroForceController:
    """Commands zero force on every step (no estimator, no state); batched over seeds too."""

    name = "zero_force"

    def __init__(self) -> None:
        self._zero = np.zeros(3)

    def reset(self, ctx: ControlContext) -> None:
        self._zero = np.zeros(3)

    def step(self, obs: Observation) -> np.ndarray:
        return self._zero.copy()

    def reset_batch(self, ctxs: Sequence[ControlContext]) -> None:
        self._zeros = np.zeros((len(ctxs), 3))

    def step_batch(self, obs: ObservationBatch) -> np.ndarray:
        return self._zeros.copy()
