"""check-controller's step-time check holds a decision step to the sampling time T (the command
is due within one control period), not to T x decision period."""

from __future__ import annotations

import time

import numpy as np
import pytest

from workbench.sim.contract import check_step_time, short_scenario
from workbench.sim.runner import run


class SlowDecisions:
    """Decides every 10 steps, each decision taking `sleep_s` (a sleep: a lower bound)."""

    name = "slow_decisions"
    decision_period = 10

    def __init__(self, sleep_s: float) -> None:
        self.sleep_s = sleep_s

    def reset(self, ctx) -> None:
        self.tau = np.zeros(3)

    def step(self, obs) -> np.ndarray:
        if self.sleep_s and obs.k % self.decision_period == 0:  # sleep(0) would yield the core
            time.sleep(self.sleep_s)
        return self.tau


@pytest.mark.serial  # the fast twin's decision steps are held to T on the wall clock
def test_a_decision_step_longer_than_T_fails_though_shorter_than_the_decision_period():
    sc = short_scenario(1, 0.5)  # T = 0.01 s, decision period 0.1 s
    slow = check_step_time(run(sc, SlowDecisions(0.02), seed=0), sc)
    assert not slow.ok and "sampling time T = 10000 us" in slow.reason
    fast = check_step_time(run(sc, SlowDecisions(0.0), seed=0), sc)
    assert fast.ok, fast.line()
