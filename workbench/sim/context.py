"""What a controller is told at reset (`ControlContext`): the scenario's sampling time, gains,
noise the filters assume, thruster limit and, only if it asks, the nominal vehicle model.
Apart from the runner so that checking a controller against a scenario (the study file's
reset check) needs no closed loop."""

from __future__ import annotations

from typing import Any

import numpy as np

from controllers.base import ControlContext, NominalModel
from workbench.sim.scenario import Scenario

__all__ = ["control_context", "nominal_model"]


def nominal_model(scenario: Scenario) -> NominalModel:
    """What a model-based controller is told: the *nominal* vehicle, never the scaled plant."""
    v = scenario.vehicle
    return NominalModel(
        mass=v.mass(),
        linear_drag=v.linear_drag(),
        quadratic_drag=v.quadratic_drag(),
        restoring=v.restoring(),
    )


def control_context(
    scenario: Scenario, controller: Any, rng: np.random.Generator
) -> ControlContext:
    wants_model = bool(getattr(controller, "needs_nominal_model", False))
    return ControlContext(
        T=scenario.T,
        m_rb=scenario.vehicle.m,
        kp=np.asarray(scenario.kp, float),
        kd=np.asarray(scenario.kd, float),
        q=scenario.noise.q_array,
        r=scenario.noise.r_array,
        tau_max=np.full(3, scenario.tau_max),
        psi_c=scenario.psi_c,
        n_steps=scenario.n_steps,
        rng=rng,
        nominal=nominal_model(scenario) if wants_model else None,
    )
