"""The typed values and tables of a scenario file: top-level fields of their type, [vehicle],
[noise] and [reference] (`workbench.sim.scenario.with_overrides` calls these). No code is
executed; every error is a `ScenarioError` naming the key, the value and what is allowed."""

from __future__ import annotations

import dataclasses
import math
import numbers
from dataclasses import replace
from typing import TYPE_CHECKING, Any

import numpy as np

from workbench.errors import ScenarioError, did_you_mean
from workbench.sim.model import VehicleParams
from workbench.sim.noise import PAPER_CASES, PROCESS_NOISE_MODES, NoiseCase
from workbench.sim.reference import REFERENCE_KINDS, Reference

if TYPE_CHECKING:
    from workbench.sim.scenario import Scenario


def coerce_top(key: str, value: Any, default: Any) -> Any:
    if key == "tau_max" and isinstance(value, str) and value.lower() in ("inf", "none"):
        return math.inf
    if isinstance(default, tuple):
        if not isinstance(value, list):
            raise ScenarioError(f"{key}={value!r}: expected a list of {len(default)} numbers")
        return tuple(as_number(key, v) for v in value)
    if isinstance(default, bool) or key in ("seed", "noise_case"):
        if key == "noise_case" and value is None:
            return None
        if not isinstance(value, numbers.Integral) or isinstance(value, (bool, np.bool_)):
            raise ScenarioError(f"{key}={value!r}: expected an integer")
        return int(value)  # numpy integers from a Python caller included
    if isinstance(default, float):
        return as_number(key, value)
    if isinstance(default, str) and not isinstance(value, str):
        raise ScenarioError(f"{key}={value!r}: expected a string")
    return value


def as_number(key: str, value: Any) -> float:
    """A real number as a float (numpy's np.float32 / np.int64 included, bool not)."""
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, numbers.Real):
        raise ScenarioError(f"{key}={value!r}: expected a number")
    return float(value)


def as_table(name: str, value: Any) -> dict[str, Any]:
    if not isinstance(value, dict):
        raise ScenarioError(f"{name}={value!r}: expected a table")
    return value


def vehicle_table(value: Any, base: VehicleParams) -> VehicleParams:
    """`vehicle = "NAME"` (a preset, workbench/data/vehicles.toml), or a table of fields over
    `base`, or over a preset named by its `preset` key."""
    from workbench.sim.vehicles import vehicle_preset

    if isinstance(value, str):
        return vehicle_preset(value)
    table = dict(as_table("vehicle", value))
    if "preset" in table:
        base = vehicle_preset(table.pop("preset"))
    allowed = {f.name for f in dataclasses.fields(VehicleParams)}
    for key, v in table.items():
        if key not in allowed:
            raise ScenarioError(
                f"vehicle.{key}: unknown key; allowed: preset, {', '.join(sorted(allowed))}"
                + did_you_mean(key, allowed)
            )
        as_number(f"vehicle.{key}", v)
    return replace(base, **{k: float(v) for k, v in table.items()})


def noise_table(value: Any, base: Scenario) -> tuple[NoiseCase, int | None, str]:
    table = as_table("noise", value)
    allowed = {"case", "q", "r", "mode"}
    for key in table:
        if key not in allowed:
            raise ScenarioError(
                f"noise.{key}: unknown key; allowed: {', '.join(sorted(allowed))}"
                + did_you_mean(key, allowed)
            )
    mode = table.get("mode", base.process_noise)
    if mode not in PROCESS_NOISE_MODES:
        raise ScenarioError(f"noise.mode={mode!r}: allowed one of {', '.join(PROCESS_NOISE_MODES)}")
    if "case" in table:
        case = table["case"]
        if case not in PAPER_CASES or isinstance(case, bool):
            raise ScenarioError(f"noise.case={case!r}: allowed 1, 2 or 3")
        if "q" in table or "r" in table:
            raise ScenarioError("noise.case: give either case or q and r, not both")
        return PAPER_CASES[case], case, mode
    if "q" not in table and "r" not in table:  # only the mode changes
        return base.noise, base.noise_case, mode
    q = table.get("q", list(base.noise.q))
    r = table.get("r", list(base.noise.r))
    for key, vals in (("q", q), ("r", r)):
        if not isinstance(vals, list) or len(vals) != 3:
            raise ScenarioError(f"noise.{key}={vals!r}: need a list of 3 variances (x, y, z)")
        for v in vals:
            as_number(f"noise.{key}", v)
    noise = NoiseCase(q=tuple(float(v) for v in q), r=tuple(float(v) for v in r))
    try:
        noise.validate()
    except ValueError as exc:
        raise ScenarioError(str(exc)) from None
    return noise, None, mode


def reference_table(value: Any) -> Reference:
    table = dict(as_table("reference", value))
    kind = table.pop("kind", "paper")
    if kind not in REFERENCE_KINDS:
        raise ScenarioError(
            f"reference.kind={kind!r}: allowed one of {', '.join(REFERENCE_KINDS)}"
            + did_you_mean(kind, REFERENCE_KINDS)
        )
    cls = REFERENCE_KINDS[kind]
    shapes = {f.name: str(f.type) for f in dataclasses.fields(cls) if f.init}
    args: dict[str, Any] = {}
    for key, v in table.items():
        if key not in shapes:
            raise ScenarioError(
                f"reference.{key}: unknown key for kind {kind!r}; allowed: "
                f"{', '.join(sorted(shapes)) or 'none'}" + did_you_mean(key, shapes)
            )
        args[key] = reference_field(f"reference.{key}", v, shapes[key], kind)
    try:
        ref = cls(**args)
        ref.validate()
    except (ValueError, TypeError) as exc:
        raise ScenarioError(str(exc)) from None
    return ref


SHAPE_WORDS = {
    "float": "a number",
    "Triple": "a list of 3 numbers (x, y, z)",
    "tuple[float, ...]": "a list of numbers",
    "tuple[Triple, ...]": "a list of [x, y, z] points",
}


def reference_field(key: str, v: Any, shape: str, kind: str) -> Any:
    """A reference field of the shape its kind declares, or an error naming field and shape."""

    def wrong() -> ScenarioError:
        return ScenarioError(f"{key}={v!r}: for kind {kind!r} expected {SHAPE_WORDS[shape]}")

    def number(x: Any) -> float:
        if isinstance(x, bool) or not isinstance(x, (int, float)):
            raise wrong()
        return float(x)

    def triple(x: Any) -> tuple[float, float, float]:
        if not isinstance(x, list) or len(x) != 3:
            raise wrong()
        return (number(x[0]), number(x[1]), number(x[2]))

    if shape == "float":
        return number(v)
    if not isinstance(v, list):
        raise wrong()
    if shape == "Triple":
        return triple(v)
    if shape == "tuple[Triple, ...]":
        return tuple(triple(x) for x in v)
    return tuple(number(x) for x in v)


def noise_case_as_noise(data: dict[str, Any]) -> dict[str, Any]:
    """A top-level `noise_case = N` means the paper's case N: its Q and R, not only its label
    (which alone would print case N beside another case's noise)."""
    if "noise_case" not in data:
        return data
    case = data["noise_case"]
    if "noise" in data:
        raise ScenarioError("noise_case: give either noise_case or a [noise] table, not both")
    if case is None:
        raise ScenarioError("noise_case=None: for custom noise give noise.q and noise.r")
    if case not in PAPER_CASES or isinstance(case, bool):
        raise ScenarioError(f"noise_case={case!r}: allowed 1, 2 or 3")
    rest = {k: v for k, v in data.items() if k != "noise_case"}
    return {**rest, "noise": {"case": case}}
