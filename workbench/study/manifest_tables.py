"""The manifest's controller and scenario tables: what ran, with the options in force."""

from __future__ import annotations

import math
from typing import Any

from workbench.sim.registry import make_controller


def controllers_table(experiments, entries, in_force) -> list[dict[str, Any]]:
    seen: dict[str, dict[str, Any]] = {}
    for exp in experiments:
        for cell in exp.cells:
            key = cell.spec.key()
            if key in seen:
                continue
            entry = entries.get(cell.spec.name)
            seen[key] = {
                "label": cell.spec.display,
                "name": cell.spec.name,
                "source": entry.source if entry else "?",
                "spec_key": key,
                "options_in_force": in_force.get(key, {}),
                "unavailable": cell.unavailable,
            }
    return sorted(seen.values(), key=lambda d: (d["name"], d["spec_key"]))


def scenarios_table(experiments) -> list[dict[str, Any]]:
    seen: dict[str, dict[str, Any]] = {}
    for exp in experiments:
        for cell in exp.cells:
            sc = cell.scenario
            seen.setdefault(
                sc.digest(),
                {
                    "name": sc.name,
                    "digest": sc.digest(),
                    "T": sc.T,
                    "duration": sc.duration,
                    "steady_start": sc.steady_start,
                    "noise_case": sc.noise_case,
                    "process_noise": sc.process_noise,
                    "position": sc.position,
                    "position_sigma": sc.position_sigma,
                    "measurement": sc.measurement,
                    "q": list(sc.noise.q),
                    "r": list(sc.noise.r),
                },
            )
    return sorted(seen.values(), key=lambda d: (d["name"], d["digest"]))


def own_limit(ctrl: Any) -> float:
    """A controller's own thrust limit (its `tau_limit`, N), inf when it declares none."""
    try:
        value = float(getattr(ctrl, "tau_limit", math.inf))
    except (TypeError, ValueError):
        return math.inf
    return value if value > 0 else math.inf


def limits_table(experiments, entries) -> list[dict[str, Any]]:
    """Per (controller spec, scenario): the plant's limit (the scenario's tau_max), the
    controller's own and the one in force (the smaller), N; None for no limit (JSON has no inf).

    Each spec is built once more here (cheap: no run), so the table says what the runs used.
    A hidden reference experiment (`Experiment.reference`) is left out."""
    own: dict[str, float] = {}
    seen: dict[tuple[str, str], dict[str, Any]] = {}
    for exp in experiments:
        for cell in exp.cells if not exp.reference else ():
            key = cell.spec.key()
            if key not in own:
                try:
                    own[key] = own_limit(make_controller(cell.spec, entries))
                except Exception:  # noqa: BLE001 - a broken controller: its runs report it
                    own[key] = math.inf
            sc = cell.scenario
            seen.setdefault(
                (key, sc.digest()),
                {
                    "controller": cell.spec.display,
                    "spec_key": key,
                    "scenario": sc.name,
                    "digest": sc.digest(),
                    "plant_limit": _finite(sc.tau_max),
                    "own_limit": _finite(own[key]),
                    "limit": _finite(min(sc.tau_max, own[key])),
                },
            )
    return list(seen.values())


def _finite(value: float) -> float | None:
    return None if math.isinf(value) else float(value)
