"""Fitting the paper's readings to one of its tables: which combination of the readings it
leaves open (and of the parameters it does not state) brings our cells closest to its cells.

A *reading* is a choice the paper leaves open, with the value the tables use first:
the EnKF forecast, eq. (15), the linear controller's form, the MPC's prediction model (controller
options, each taken only by the controllers it belongs to), and the process noise, the position
source and the EnKF's observation (scenario fields, the same world for every controller of the
table). A *combination* picks one value of each; its cells are the table's paper cells
(controller x noise case x N) run with it. The steady window's start, which the paper never
states, is a parameter of the comparison, not of the runs: every window is scored from the same
rows (`workbench.study.fit_score`).

Nothing here runs anything: `fit_study` lays a fit out as experiments (one per combination, on
the fit seeds; `workbench.study.fit_run` adds the confirmation of the closest ones on the
held-out seeds) and the engine runs them.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass, field
from typing import Any

from workbench.errors import UserError
from workbench.sim.registry import ControllerSpec, merge_options
from workbench.study.experiments import Cell, Experiment, Plan, paper_row
from workbench.study.fit_readings import (
    DEFAULT_VALUES,
    PARAMETERS,
    READINGS,
    describe,
    is_scenario_field,
    valid,
)

FIT_TABLES = ("table3", "table5", "table7")
TABLE_CONTROLLERS = {
    "table3": ("enkf_tde",),
    "table5": ("linear", "tdc", "enkf_tde"),
    "table7": ("mpc", "enkf_tde"),
}
ESTIMATOR = "estimator_options"


class FitError(UserError):
    """A bad fit request: one line naming the key, the value and what is allowed."""


# the comparison window: the paper states steady state for Tables 3 and 7 (start unstated) and no
# window for Table 5; "steady" is the scenario's steady_start, "from_Ns" the RMS over t >= N s
STEADY_WINDOWS = ("steady", "from_10s", "from_30s", "from_40s", "from_60s")
WINDOWS = {
    "table3": STEADY_WINDOWS,
    "table5": ("whole", *STEADY_WINDOWS),
    "table7": STEADY_WINDOWS,
}
PAPER_WINDOW = {"table3": "steady", "table5": "whole", "table7": "steady"}


@dataclass(frozen=True)
class FitSpace:
    """The readings searched for one table (name -> values, the tables' own value first)."""

    table: str
    choices: dict[str, tuple[Any, ...]]
    windows: tuple[str, ...]

    def combinations(self) -> list[dict[str, Any]]:
        """Every valid combination (a grid), the tables' own readings first."""
        names = list(self.choices)
        grid = (dict(zip(names, v, strict=True)) for v in itertools.product(*self.choices.values()))
        return [c for c in grid if valid(c)]

    def default(self) -> dict[str, Any]:
        return {k: v[0] for k, v in self.choices.items()}


def check_table(table: Any, where: str = "table") -> str:
    """'table5', 'Table 5', 5 -> 'table5'; else a FitError naming the allowed tables."""
    text = str(table).lower().replace(" ", "")
    text = text if text.startswith("table") else f"table{text}"
    if text not in FIT_TABLES:
        allowed = ", ".join(t.removeprefix("table") for t in FIT_TABLES)
        raise FitError(f"{where} = {table!r}: allowed one of {allowed}")
    return text


def relevant(table: str) -> list[str]:
    """The readings that change some cell of the table (scenario readings always do)."""
    ctrls = set(TABLE_CONTROLLERS[table])
    readings = [
        r.name for r in READINGS.values() if r.where == "scenario" or ctrls & set(r.controllers)
    ]
    return readings + list(PARAMETERS)


def fit_space(
    table: str,
    choices: dict[str, Any] | None = None,
    windows: Any = None,
    where: str = "space",
) -> FitSpace:
    """The space of one table: the default (every relevant reading) or the user's `choices`
    (reading -> list of values; a reading left out keeps the tables' value, and a reading
    listed always has the tables' value too, first)."""
    table = check_table(table)
    names = relevant(table)
    if choices is None:
        chosen = {n: DEFAULT_VALUES.get(n, READINGS[n].values) for n in names if n in READINGS}
    else:
        if not isinstance(choices, dict):
            raise FitError(f"{where} = {choices!r}: expected a table of reading = [values]")
        chosen = {}
        for name, values in choices.items():
            if name not in names:
                raise FitError(
                    f"{where}.{name}: not a reading of {table}; allowed: {', '.join(names)}"
                )
            if not isinstance(values, list) or not values:
                raise FitError(f"{where}.{name} = {values!r}: expected a non-empty list")
            if name in PARAMETERS:
                p = PARAMETERS[name]
                for v in values:
                    if (
                        isinstance(v, bool)
                        or not isinstance(v, int | float)
                        or not p.lo <= v <= p.hi
                    ):
                        raise FitError(
                            f"{where}.{name}: value {v!r}: allowed numbers {p.lo:g}..{p.hi:g} "
                            f"{p.unit}"
                        )
                values = [float(v) for v in values]
                first = p.default
            else:
                allowed = READINGS[name].values
                for v in values:
                    if v not in allowed:
                        raise FitError(
                            f"{where}.{name}: value {v!r}: allowed {', '.join(map(repr, allowed))}"
                        )
                first = allowed[0]
            if len(set(values)) != len(values):
                raise FitError(f"{where}.{name} = {values!r}: a value is listed twice")
            # the tables' own value always, first: the first combination is the tables' readings
            chosen[name] = (first, *(v for v in values if v != first))
    return FitSpace(table, chosen, _windows(table, windows, f"{where} windows"))


def _windows(table: str, windows: Any, where: str) -> tuple[str, ...]:
    allowed = WINDOWS[table]
    if windows is None:
        return allowed
    if not isinstance(windows, list) or not windows or any(w not in allowed for w in windows):
        raise FitError(f"{where} = {windows!r}: allowed a list of {', '.join(allowed)}")
    return tuple(dict.fromkeys(windows))


# --- cells ----------------------------------------------------------------------------------------


def paper_cells(table: str, paper: Any) -> list[tuple[str, int, int | None]]:
    """(controller, noise case, N) of every RMS cell the paper prints in the table, in its
    order (`paper` is the paper_tables.csv frame)."""
    rows = paper[(paper["table"] == table) & paper["metric"].astype(str).str.startswith("rms")]
    out: list[tuple[str, int, int | None]] = []
    for _, r in rows.iterrows():
        n = r["ensemble_N"]
        key = (str(r["controller"]), int(r["noise_case"]), None if n != n else int(n))
        if key not in out:
            out.append(key)
    return out


def _spec(plan: Plan, controller: str, n: int | None, combo: dict[str, Any]) -> ControllerSpec:
    """The controller of a paper cell under a combination: the tables' spec (as
    `workbench.study.experiments` builds it) with the readings that apply to it; a reading at
    the tables' value is left out, so the spec key is the tables' own."""
    base: dict[str, Any] = {
        "linear": {"form": "pd"},
        "tdc": {"estimator": "raw"},
        "enkf_tde": {ESTIMATOR: {"n_ensemble": n}},
        "mpc": {"backend": "casadi"},
    }[controller]
    label = {"linear": "Linear (PD)", "tdc": "TDC", "mpc": "MPC (casadi)"}.get(
        controller, f"EnKF-TDE (N={n})"
    )
    extra: dict[str, Any] = {}
    for name, value in combo.items():
        if is_scenario_field(name):
            continue
        r = READINGS[name]
        if controller not in r.controllers or value == r.values[0]:
            continue
        if r.where == "estimator":
            extra.setdefault(ESTIMATOR, {})[name] = value
        else:
            extra[name] = value
    options = merge_options(merge_options(plan.options.get(controller, {}), base), extra)
    return ControllerSpec(controller, options, label)


def combo_cells(
    table: str,
    combo: dict[str, Any],
    plan: Plan,
    paper: Any,
    seeds: tuple[int, ...],
) -> tuple[Cell, ...]:
    """The table's paper cells run under one combination, on `seeds`."""
    fields = {k: v for k, v in combo.items() if is_scenario_field(k)}
    suffix = "-mpc" if table == "table7" else ""
    return tuple(
        Cell(
            {"controller": controller, "case": case, "N": n},
            plan.scenario(f"paper-case{case}{suffix}", **fields),
            _spec(plan, controller, n, combo),
            seeds,
            paper_row(table, controller, case, n),
        )
        for controller, case, n in paper_cells(table, paper)
    )


@dataclass(frozen=True)
class FitRequest:
    """One fit: the tables (each with its space), the fit seeds the combinations are scored
    on and the held-out seeds the closest ones are confirmed on (disjoint)."""

    spaces: tuple[FitSpace, ...]
    fit_seeds: tuple[int, ...]
    confirm_seeds: tuple[int, ...]
    meta: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        common = sorted(set(self.fit_seeds) & set(self.confirm_seeds))
        if common:
            raise FitError(
                f"confirm_seeds: seed {common[0]} is also a fit seed; the seeds that choose a "
                "combination and the seeds that report it must be disjoint"
            )


def trial_name(table: str, k: int) -> str:
    return f"fit_{table}_{k:03d}"


def confirm_name(table: str, which: str) -> str:
    return f"fit_{table}_confirm_{which}"


def fit_experiments(req: FitRequest, plan: Plan, paper: Any) -> list[Experiment]:
    """One experiment per (table, combination) on the fit seeds: the trials of the grid."""
    out = []
    for space in req.spaces:
        default = space.default()
        for k, combo in enumerate(space.combinations()):
            out.append(
                Experiment(
                    trial_name(space.table, k),
                    f"{space.table}: {describe(combo, default)}",
                    space.table,
                    "rms",
                    combo_cells(space.table, combo, plan, paper, req.fit_seeds),
                    note=describe(combo),
                    part="fit",
                    verdict=False,
                )
            )
    return out


def confirm_experiment(
    req: FitRequest, table: str, which: str, combo: dict[str, Any], plan: Plan, paper: Any
) -> Experiment:
    """A combination's cells on the held-out seeds (`which`: default, best, realizable)."""
    return Experiment(
        confirm_name(table, which),
        f"{table}, {which}: {describe(combo)}",
        table,
        "rms",
        combo_cells(table, combo, plan, paper, req.confirm_seeds),
        note=describe(combo),
        part="fit",
        verdict=False,
    )


def request_meta(req: FitRequest) -> dict[str, Any]:
    """The fit as plain JSON data for the manifest (the report reads it back)."""
    return {
        **req.meta,
        "fit_seeds": list(req.fit_seeds),
        "confirm_seeds": list(req.confirm_seeds),
        "tables": [
            {
                "table": s.table,
                "choices": {k: list(v) for k, v in s.choices.items()},
                "windows": list(s.windows),
                "paper_window": PAPER_WINDOW[s.table],
                "combinations": s.combinations(),
                "trials": [trial_name(s.table, k) for k in range(len(s.combinations()))],
            }
            for s in req.spaces
        ],
    }
