"""The numeric checks of a scenario: each number field against the `Range` declared next to
it, and the derived quantities a run will use (integration steps, the scaled plant, the noise
variances, the reference over the run). Every error is a `ScenarioError` that names the fields
the user set; `workbench.sim.scenario.validate` calls these after the choice fields."""

from __future__ import annotations

import dataclasses
import math
from typing import Any

from workbench.errors import ScenarioError
from workbench.sim.fields import Range
from workbench.sim.reference import check_extent

MAX_INTEGRATION_STEPS = 10_000_000  # plant RK4 steps per run (duration / dt)
MAX_VARIANCE = 1e6  # of any process or measurement noise component


def _unit(s: Any, name: str) -> str:
    return next((f.metadata.get("unit", "") for f in dataclasses.fields(s) if f.name == name), "")


def _check_range(s: Any, name: str, value: Any, r: Range) -> None:
    if not r.contains(s, value):
        raise ScenarioError(r.message(s, name, value, _unit(s, name)))


def check_ranges(s: Any) -> None:
    """Every number field against the `Range` declared next to it, in field order (so a bound
    that names another field is checked after that field), and the periods that must divide."""
    for f in dataclasses.fields(s):
        r = f.metadata.get("range")
        if r is None:
            continue
        value = getattr(s, f.name)
        if isinstance(f.default, tuple):
            if not isinstance(value, tuple | list) or len(value) != 3:
                raise ScenarioError(f"{f.name}={list(value)!r}: need 3 values (x, y, z)")
            for v in value:
                _check_range(s, f.name, v, r)
        else:
            _check_range(s, f.name, value, r)
        if f.name == "T":
            ratio = s.T / s.dt
            if abs(ratio - round(ratio)) > 1e-9 * max(1.0, ratio) or round(ratio) < 1:
                raise ScenarioError(f"T={s.T!r}: must be a positive multiple of dt={s.dt!r}")
        if f.name == "duration":
            steps = s.duration / s.T
            if abs(steps - round(steps)) > 1e-9 * max(1.0, steps):
                raise ScenarioError(f"duration={s.duration!r}: must be a multiple of T={s.T!r}")
    if s.current_sigma > 0 and s.current_tau <= 0:
        raise ScenarioError("current_sigma>0 needs current_tau>0 (the Gauss-Markov time constant)")


def check_derived(s: Any) -> None:
    """What the run will use, after every scaling and override; errors name the user's fields."""
    integration_steps = s.duration / s.dt
    if integration_steps > MAX_INTEGRATION_STEPS:
        raise ScenarioError(
            f"dt={s.dt!r} with duration={s.duration!r}: {integration_steps:.3g} integration "
            f"steps per run; allowed at most {MAX_INTEGRATION_STEPS:,} (raise dt or shorten "
            "the run)"
        )
    plant = s.plant_vehicle()
    scale_of = {"m": "added_mass_scale", "k": "drag_scale", "W": "buoyancy_scale"}
    for f in dataclasses.fields(plant):
        value = getattr(plant, f.name)
        if value is None:
            continue
        scale = scale_of["m" if f.name.startswith("m_") else "k" if f.name[0] == "k" else "W"]
        bad = not math.isfinite(value) or (f.name.startswith("m_") and value <= 0)
        if f.name != "m" and bad:
            raise ScenarioError(
                f"{scale}={getattr(s, scale)!r} with vehicle.{f.name}="
                f"{getattr(s.vehicle, f.name)!r} (vehicle.m={s.vehicle.m!r}): the plant's "
                f"{f.name} would be {value:.4g}; allowed a finite value"
                + (" > 0 kg" if f.name.startswith("m_") else "")
            )
    for name, values in (("q", s.noise.q), ("r", s.noise.r)):
        if any(v > MAX_VARIANCE for v in values):
            raise ScenarioError(
                f"noise.{name}={list(values)!r}: allowed variances <= {MAX_VARIANCE:g}"
            )
    try:
        check_extent(s.reference, s.duration, 2 * s.T)  # the controller previews one step
    except ValueError as exc:
        raise ScenarioError(str(exc)) from None
