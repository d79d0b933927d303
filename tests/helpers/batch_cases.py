"""Short scenarios that the batched-loop and batch-task tests share."""

from __future__ import annotations

from workbench.sim.reference import StepReference
from workbench.sim.scenario import builtin_scenario


def short(name: str, duration: float = 5.0, **changes):
    return builtin_scenario(name).with_(duration=duration, steady_start=duration / 2, **changes)


def drifting(bound: float = 4.0):
    """Velocity noise and a set point at the start: the position drifts, some seeds leave the
    bound mid-run (at different steps) and some never do."""
    return short(
        "paper-case2",
        duration=10.0,
        process_noise="velocity",
        reference=StepReference(target=(0.0, 0.0, 0.0)),
        divergence_bound=bound,
    )
