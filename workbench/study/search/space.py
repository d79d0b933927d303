"""The space of a search: named parameters, each a range (linear or log, float or integer) or a
list of choices, and how one point of it changes a scenario or a controller's options.

A parameter's name says what it sets:
  - a controller option: `lam`, `estimator`, or an estimator's `estimator_options.q_scale`
    (in the space of a controller, `[search.space.<label>]`);
  - a scenario field: `drag_scale`, `T`, a sub-table field `noise.r`, `reference.radius`, or
    one component of a vector field, `current.x` / `current.y` / `current.z` (`kp.x`, ...)
    (in the scenario's space, `[search.space.scenario]`).
Every value a search may try is checked when the space is read: both ends of a range (and
every choice) must build a valid scenario or controller, so a bad range is one line naming
the parameter before any run, not a failed trial later.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from workbench.errors import UserError
from workbench.sim.scenario import Scenario
from workbench.study.sweeps import with_field, with_option

VECTOR_AXES = {"x": 0, "y": 1, "z": 2}
RANGE_KEYS = ("low", "high", "log", "int", "step")
MAX_CHOICES = 1000


@dataclass(frozen=True)
class Param:
    """One dimension: `low`..`high` (log scale if `log`; integers if `integer`; a grid step for
    the grid sampler) or `choices`."""

    name: str
    low: float | None = None
    high: float | None = None
    log: bool = False
    integer: bool = False
    step: float | None = None
    choices: tuple[Any, ...] = ()

    @property
    def is_choice(self) -> bool:
        return bool(self.choices)

    def grid(self, points: int) -> list[Any]:
        """The values the grid sampler tries: the choices, or `step` apart (else `points`
        values, evenly spaced on the parameter's scale) from low to high."""
        if self.is_choice:
            return list(self.choices)
        lo, hi = float(self.low), float(self.high)  # type: ignore[arg-type]
        if self.step is not None:
            n = int(math.floor((hi - lo) / self.step + 1e-9)) + 1
            values = [lo + i * self.step for i in range(n)]
        elif self.log:
            values = [math.exp(v) for v in _linspace(math.log(lo), math.log(hi), points)]
        else:
            values = _linspace(lo, hi, points)
        if self.integer:
            return sorted({int(round(v)) for v in values})
        return values

    def as_dict(self) -> dict[str, Any]:
        if self.is_choice:
            return {"name": self.name, "choices": list(self.choices)}
        return {
            "name": self.name,
            "low": self.low,
            "high": self.high,
            "log": self.log,
            "int": self.integer,
            "step": self.step,
        }


def _linspace(lo: float, hi: float, n: int) -> list[float]:
    if n <= 1:
        return [lo]
    return [lo + (hi - lo) * i / (n - 1) for i in range(n)]


@dataclass(frozen=True)
class Space:
    """The parameters of one searched object (a controller's options, or the scenario)."""

    params: tuple[Param, ...]

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(p.name for p in self.params)

    def suggest(self, trial: Any, prefix: str = "") -> dict[str, Any]:
        """The point an optuna trial asks for (its parameters named `prefix + name`)."""
        out: dict[str, Any] = {}
        for p in self.params:
            key = prefix + p.name
            if p.is_choice:
                out[p.name] = trial.suggest_categorical(key, list(p.choices))
            elif p.integer:
                step = 1 if p.step is None else int(p.step)
                out[p.name] = trial.suggest_int(key, int(p.low), int(p.high), step=step, log=p.log)
            else:
                out[p.name] = trial.suggest_float(key, p.low, p.high, step=p.step, log=p.log)
        return out


def parse_param(name: Any, value: Any, where: str, fail: Callable[[str], UserError]) -> Param:
    """`name = { low = 0.1, high = 2.0, log = true }`, `{ low = 1, high = 8, int = true }` or
    `{ choices = ["raw", "enkf"] }`; a bare list is the choices."""
    if not isinstance(name, str) or not name:
        raise fail(f"{where}: a parameter needs a name")
    here = f"{where} {name}"
    if isinstance(value, list):
        value = {"choices": value}
    if not isinstance(value, Mapping):
        raise fail(
            f"{here} = {value!r}: expected {{ low = ..., high = ... }} (log, int, step optional) "
            "or { choices = [...] }"
        )
    if "choices" in value:
        extra = sorted(set(value) - {"choices"})
        if extra:
            raise fail(f"{here} {extra[0]}: not allowed with choices")
        choices = value["choices"]
        if not isinstance(choices, list) or not 1 <= len(choices) <= MAX_CHOICES:
            raise fail(f"{here} choices = {choices!r}: expected a list of 1..{MAX_CHOICES} values")
        if not all(isinstance(c, str | int | float | bool) for c in choices):
            raise fail(f"{here} choices = {choices!r}: allowed text, numbers or true/false")
        if len({(type(c).__name__, c) for c in choices}) != len(choices):
            raise fail(f"{here} choices = {choices!r}: a choice is listed twice")
        return Param(name, choices=tuple(choices))
    unknown = sorted(set(value) - set(RANGE_KEYS))
    if unknown:
        raise fail(f"{here} {unknown[0]}: unknown key; allowed: {', '.join(RANGE_KEYS)}, choices")
    lo, hi = value.get("low"), value.get("high")
    for key, v in (("low", lo), ("high", hi)):
        if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
            raise fail(f"{here} {key} = {v!r}: expected a finite number")
    if not lo < hi:  # type: ignore[operator]
        raise fail(f"{here} low = {lo!r}, high = {hi!r}: allowed low < high")
    flags = {k: value.get(k, False) for k in ("log", "int")}
    for key, v in flags.items():
        if not isinstance(v, bool):
            raise fail(f"{here} {key} = {v!r}: allowed true or false")
    if flags["log"] and lo <= 0:  # type: ignore[operator]
        raise fail(f"{here} low = {lo!r}: a log range needs low > 0")
    step = value.get("step")
    if step is not None:
        if isinstance(step, bool) or not isinstance(step, int | float) or not 0 < step <= hi - lo:
            raise fail(f"{here} step = {step!r}: allowed a number in (0, high - low]")
        if flags["log"]:
            raise fail(f"{here} step: not allowed with log = true")
    whole = int(lo) == lo and int(hi) == hi and (step is None or int(step) == step)
    if flags["int"] and not whole:
        raise fail(f"{here}: an integer range needs integer low, high and step")
    return Param(
        name,
        low=int(lo) if flags["int"] else float(lo),  # type: ignore[arg-type]
        high=int(hi) if flags["int"] else float(hi),  # type: ignore[arg-type]
        log=flags["log"],
        integer=flags["int"],
        step=None if step is None else float(step),
    )


def parse_space(table: Any, where: str, fail: Callable[[str], UserError]) -> Space:
    """A TOML table of parameters -> Space (at least one parameter)."""
    if not isinstance(table, Mapping) or not table:
        raise fail(f"{where} = {table!r}: expected a table of at least one parameter")
    return Space(tuple(parse_param(k, v, where, fail) for k, v in table.items()))


def corners(space: Space) -> list[dict[str, Any]]:
    """Points that together reach every end of every range and every choice: what the
    validators check before a search starts (one parameter at a time, the others at low)."""
    base = {p.name: (p.choices[0] if p.is_choice else p.low) for p in space.params}
    out = [base]
    for p in space.params:
        values = list(p.choices[1:]) if p.is_choice else [p.high]
        out += [{**base, p.name: v} for v in values]
    return out


# --- applying a point -----------------------------------------------------------------------


def options_at(options: Mapping[str, Any], point: Mapping[str, Any]) -> dict[str, Any]:
    """A controller's options with the point's options set (estimator options key by key)."""
    out = dict(options)
    for name, value in point.items():
        out = with_option(out, name, value)
    return out


def scenario_data_at(
    data: Mapping[str, Any], built: Scenario, point: Mapping[str, Any]
) -> dict[str, Any]:
    """Scenario data with the point's fields set; `current.x` sets one component of the
    vector field `current` (the built scenario's other components kept)."""
    out = dict(data)
    for name, value in point.items():
        field, dot, axis = name.partition(".")
        vector = getattr(built, field, None) if dot else None
        if dot and axis in VECTOR_AXES and isinstance(vector, tuple):
            current = list(out.get(field, vector))
            current[VECTOR_AXES[axis]] = value
            out[field] = current
        else:
            out = with_field(out, built, name, value)
    return out


SCENARIO_PREFIX = "scenario."


def split_point(
    point: Mapping[str, Any], all_scenario: bool = False
) -> tuple[dict[str, Any], dict[str, Any]]:
    """(controller options, scenario fields) of a point: in a controller's space a scenario
    field is named `scenario.<field>` (TDC's gains are the scenario's `kp` and `kd`); in the
    scenario's own space (`all_scenario`) every name is a scenario field."""
    if all_scenario:
        return {}, dict(point)
    options = {k: v for k, v in point.items() if not k.startswith(SCENARIO_PREFIX)}
    fields = {
        k.removeprefix(SCENARIO_PREFIX): v
        for k, v in point.items()
        if k.startswith(SCENARIO_PREFIX)
    }
    return options, fields


def plain_point(point: Mapping[str, Any]) -> dict[str, Any]:
    """A point as plain JSON values (numpy and optuna numbers as Python ones)."""
    out: dict[str, Any] = {}
    for k, v in point.items():
        if isinstance(v, bool | str) or v is None:
            out[k] = v
        elif isinstance(v, int) or (
            hasattr(v, "is_integer") and type(v).__name__.startswith("int")
        ):
            out[k] = int(v)
        else:
            out[k] = float(v)
    return out


def describe(point: Mapping[str, Any], names: Sequence[str] | None = None) -> str:
    """`lam=0.8, T=0.05`: a point in one line."""
    keys = list(point) if names is None else [n for n in names if n in point]
    return ", ".join(f"{k}={_fmt(point[k])}" for k in keys)


def _fmt(v: Any) -> str:
    return f"{v:.4g}" if isinstance(v, float) else repr(v) if isinstance(v, str) else str(v)
