"""Sweeps of a study file: which fields can be swept, one field set in scenario data, and the
cartesian product of several sweeps."""

from __future__ import annotations

import copy
import dataclasses
import itertools
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

from controllers.estimator_registry import NAMESPACE as ESTIMATOR_OPTIONS
from workbench.sim.scenario import Scenario

SUB_TABLES = ("vehicle", "noise", "reference")


@dataclass(frozen=True)
class Sweep:
    field: str
    values: tuple[Any, ...]

    @property
    def controller(self) -> tuple[str, str] | None:
        """(label, option) for a controller-option sweep, else None; an option of the
        controller's estimator is `estimator_options.<key>`."""
        if not self.field.startswith("controller."):
            return None
        label, _, option = self.field.removeprefix("controller.").rpartition(".")
        inner = f".{ESTIMATOR_OPTIONS}"
        if label.endswith(inner) and label != inner[1:]:
            return label.removesuffix(inner), f"{ESTIMATOR_OPTIONS}.{option}"
        return label, option


def with_option(options: dict[str, Any], option: str, value: Any) -> dict[str, Any]:
    """A controller's options with one option set: `lam`, or `estimator_options.q_scale` (the
    other estimator options kept)."""
    table, dot, key = option.partition(".")
    if dot and table == ESTIMATOR_OPTIONS:
        inner = options.get(table)
        inner = dict(inner) if isinstance(inner, dict) else {}
        return {**options, table: {**inner, key: value}}
    return {**options, option: value}


def scenario_fields() -> list[str]:
    """The scenario fields a sweep can name (sub-table fields as table.key)."""
    top = [f.name for f in dataclasses.fields(Scenario) if f.name not in SUB_TABLES]
    top.remove("name")
    top.remove("seed")  # the study's own `seeds`
    return (
        top
        + ["vehicle.<field>", "noise.q", "noise.r", "noise.case", "noise.mode"]
        + ["reference.<field>"]
    )


def check_scenario_field(name: str, where: str, fail: Any) -> None:
    if name == "seed":
        raise fail(f"{where}: a run's seed is not a scenario field to sweep: give the seeds in "
                   "the study's `seeds` key (a count or a list)")  # fmt: skip
    table, dot, key = name.partition(".")
    top = {f.name for f in dataclasses.fields(Scenario)} - set(SUB_TABLES) - {"name", "seed"}
    ok = (not dot and name in top) or (dot and table in SUB_TABLES and key and "." not in key)
    if not ok:
        raise fail(
            f"{where}: unknown sweep field; allowed: {', '.join(scenario_fields())} or "
            "controller.<label>.<option> (controller.<label>.estimator_options.<key>)"
        )


def with_field(data: dict[str, Any], built: Scenario, name: str, value: Any) -> dict[str, Any]:
    """Scenario data with one field set: `T`, `vehicle.m_u`, `noise.r`, `reference.radius`.

    Sub-tables start from the built scenario's values, so `noise.r` keeps the scenario's q and
    `reference.radius` keeps its reference kind and other fields."""
    d = copy.deepcopy(data)
    if name == "noise_case":  # the paper's case: its Q and R, as noise.case
        name = "noise.case"
    table, dot, key = name.partition(".")
    if not dot:
        d[name] = value
        return d
    if table == "noise" and "noise_case" in d:  # the scenario's `noise_case = N` as its table
        d["noise"] = {"case": d.pop("noise_case"), **d.get("noise", {})}
    if table == "reference":
        ref = built.reference
        sub = {k: _plain(v) for k, v in dataclasses.asdict(ref).items()}
        sub["kind"] = ref.kind
    elif table == "noise" and key in ("q", "r"):
        sub = {"q": list(built.noise.q), "r": list(built.noise.r), "mode": built.process_noise}
    elif table == "noise":  # noise.case replaces q and r; noise.mode keeps the case or q, r
        sub = dict(d.get("noise", {}))
        if key == "case":
            sub.pop("q", None)
            sub.pop("r", None)
    else:
        sub = dict(d.get(table, {}))
    sub[key] = value
    d[table] = sub
    return d


def _plain(v: Any) -> Any:
    return [_plain(x) for x in v] if isinstance(v, tuple | list) else v


def sweep_points(sweeps: Sequence[Sweep]) -> list[dict[str, Any]]:
    """The cartesian product of the sweeps' values, in order ([{}] without sweeps)."""
    names = [s.field for s in sweeps]
    return [
        dict(zip(names, combo, strict=True))
        for combo in itertools.product(*(s.values for s in sweeps))
    ]


def same_value_key(value: Any) -> Any:
    """What makes two sweep values the same value: `1` and `1.0` are one number (they build
    the same scenario or controller), `[0.2, 0]` and `[0.2, 0.0]` one list; `true` is not 1."""
    if isinstance(value, bool):
        return ("bool", value)
    if isinstance(value, int | float):
        return ("number", float(value))
    if isinstance(value, list | tuple):
        return ("list", tuple(same_value_key(v) for v in value))
    return ("other", repr(value))
