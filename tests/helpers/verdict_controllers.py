"""Controllers for the verdict's warnings, loaded by path from a study file
(`name = "tests/helpers/verdict_controllers.py:PushAway"`)."""

from __future__ import annotations

import numpy as np

PUSH_N = -1000.0  # the constant surge force PushAway commands (against the reference)


class PushAway:
    """Commands a constant force in x whatever the error: worse than holding zero force."""

    name = "push_away"

    def reset(self, ctx) -> None:
        self.tau = np.array([PUSH_N, 0.0, 0.0])

    def step(self, obs) -> np.ndarray:
        return self.tau.copy()
