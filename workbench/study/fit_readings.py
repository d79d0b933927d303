"""The readings the paper leaves open and the numbers it does not state, as a fit searches
them (`workbench.study.fit`): each with its values (the tables' own first), where it goes
(scenario field, controller option, EnKF option), which controllers take it and which values
are oracles (unrealizable). Data, and the rules a combination of them obeys."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any


@dataclass(frozen=True)
class Reading:
    """One open reading: `values[0]` is the tables' own. `where` is "scenario" (a scenario
    field), "option" (a controller option) or "estimator" (an option of the EnKF);
    `controllers` are the paper's controllers an option applies to; `oracle` the values that
    hand the controller what no real vehicle has (the combination is then unrealizable)."""

    name: str
    values: tuple[str, ...]
    where: str
    controllers: tuple[str, ...] = ()
    oracle: tuple[str, ...] = ()
    doc: str = ""


READINGS: dict[str, Reading] = {
    r.name: r
    for r in (
        Reading(
            "forecast",
            ("tde", "oracle", "printed"),
            "estimator",
            ("enkf_tde",),
            oracle=("oracle",),
            doc="the EnKF forecast: realizable TDE, eq. (41) with the true velocity, eq. (45) "
            "as printed",
        ),
        Reading(
            "reading",
            ("acceleration", "literal"),
            "option",
            ("tdc",),
            doc="eq. (15): acceleration-level or the literal velocity-level law (TDC)",
        ),
        Reading(
            "form",
            ("pd", "mrb"),
            "option",
            ("linear",),
            doc="the 'conventional linear controller': PD in force units or M_RB law",
        ),
        Reading(
            "prediction_model",
            ("nominal", "mrb"),
            "option",
            ("mpc",),
            doc="the MPC's prediction model",
        ),
        Reading(
            "process_noise",
            ("none", "per_step", "velocity", "force"),
            "scenario",
            doc="whether (and how) Q drives the vehicle",
        ),
        Reading(
            "position",
            ("dead_reckoned", "measured", "one_step"),
            "scenario",
            doc="what the controller knows of its position; measured: a fix of eta(k), ideal "
            "unless position_sigma > 0",
        ),
        Reading(
            "measurement",
            ("noisy", "true"),
            "scenario",
            oracle=("true",),
            doc="eq. (46): the EnKF observes the sensor, or the true velocity",
        ),
    )
}


@dataclass(frozen=True)
class Parameter:
    """A number the paper does not state, searched as a list of values (a scenario field):
    `default` is the tables' value; a value other than it needs `needs` (a reading's values),
    and a combination that breaks that is not run."""

    name: str
    lo: float
    hi: float
    default: float
    unit: str
    needs: tuple[str, tuple[str, ...]]
    doc: str = ""


PARAMETERS: dict[str, Parameter] = {
    p.name: p
    for p in (
        Parameter(
            "position_sigma",
            0.0,
            100.0,
            0.0,
            "m",
            ("position", ("measured", "one_step")),
            doc="std of the position fix per axis (0: an ideal position sensor)",
        ),
    )
}


def doc_of(name: str) -> str:
    item = READINGS.get(name) or PARAMETERS.get(name)
    return item.doc if item is not None else name


def is_scenario_field(name: str) -> bool:
    return name in PARAMETERS or READINGS[name].where == "scenario"


# the default space leaves out two process-noise modes that equal 'none' to about four digits
# (the 'process noise' reading of the report says why): they cannot move a fit
DEFAULT_VALUES = {"process_noise": ("none", "per_step")}


def valid(combo: dict[str, Any]) -> bool:
    """A parameter away from its default needs its reading (position_sigma: a position fix);
    the tables' own reading is assumed where the combination does not choose it."""
    for name, p in PARAMETERS.items():
        if name in combo and combo[name] != p.default:
            reading, values = p.needs
            if combo.get(reading, READINGS[reading].values[0]) not in values:
                return False
    return True


def unrealizable(combo: dict[str, Any]) -> list[str]:
    """The choices of a combination that use what no real vehicle has."""
    return [f"{k} {v}" for k, v in combo.items() if k in READINGS and v in READINGS[k].oracle]


def describe(combo: dict[str, Any], default: dict[str, Any] | None = None) -> str:
    """'forecast oracle, position measured' (only what differs from `default`, if given)."""
    items = [(k, v) for k, v in combo.items() if default is None or default.get(k) != v]
    text = ", ".join(f"{k} {v:g}" if isinstance(v, float) else f"{k} {v}" for k, v in items)
    return text or "the tables' readings"
