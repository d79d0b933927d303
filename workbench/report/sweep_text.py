"""Swept values written as what they mean: the field, the component that changes and its unit
(`current y = 0.25 m/s`), never a bare "0.0, 0.25, 0.0" tuple.

Units come from the declared field specs (`workbench.sim.fields.spec`) of the scenario and its
reference kinds; a controller option has none."""

from __future__ import annotations

import dataclasses
from typing import Any

from workbench.sim.reference import REFERENCE_KINDS
from workbench.sim.scenario import FIELD_UNITS

COMPONENTS = ("x", "y", "z")


def field_unit(field: str) -> str:
    """The declared unit of a swept scenario field ('' when it has none or is not one)."""
    if field in FIELD_UNITS:
        return FIELD_UNITS[field]
    head, _, rest = field.partition(".")
    if head == "reference" and rest:
        for kind in REFERENCE_KINDS.values():
            for f in dataclasses.fields(kind):
                if f.name == rest and f.metadata.get("unit"):
                    return str(f.metadata["unit"])
    return ""


def _scalar(v: Any) -> str:
    return f"{v:g}" if isinstance(v, float) else str(v)


def _varying(values: list[Any]) -> list[int]:
    """Indices of the components that differ between the tuple values of a sweep."""
    if not values or not all(isinstance(v, (list, tuple)) for v in values):
        return []
    n = min(len(v) for v in values)
    return [i for i in range(n) if len({repr(v[i]) for v in values}) > 1]


def _component(i: int, n: int) -> str:
    return COMPONENTS[i] if n == 3 else f"[{i}]"


def axis_label(field: str, values: list[Any]) -> str:
    """The x-axis label of a sweep: 'current y (m/s)' when one component varies."""
    unit = field_unit(field)
    u = f" ({unit})" if unit else ""
    varying = _varying(values)
    if len(varying) == 1:
        return f"{field} {_component(varying[0], len(values[0]))}{u}"
    return f"{field}{u}"


def tick_text(field: str, values: list[Any], value: Any) -> str:
    """A swept value as a tick: the varying component alone ('0.25'), or 'x 0.2, y 0.1' when
    several vary; a scalar as itself."""
    if not isinstance(value, (list, tuple)):
        return _scalar(value)
    varying = _varying(values) or list(range(len(value)))
    if len(varying) == 1:
        return _scalar(value[varying[0]])
    return ", ".join(f"{_component(i, len(value))} {_scalar(value[i])}" for i in varying)


def point_text(field: str, values: list[Any], value: Any) -> str:
    """A swept value in a sentence or title: 'current y = 0.25 m/s', 'T = 0.01 s'."""
    unit = field_unit(field)
    u = f" {unit}" if unit else ""
    if not isinstance(value, (list, tuple)):
        return f"{field} = {_scalar(value)}{u}"
    varying = _varying(values)
    if len(varying) == 1:
        i = varying[0]
        return f"{field} {_component(i, len(value))} = {_scalar(value[i])}{u}"
    shown = ", ".join(_scalar(v) for v in value)
    return f"{field} = ({shown}){u}"
