"""What a search scores: one metric of each seed's run, combined over the axes, then over the
seeds (mean, a quantile or the worst seed), to be minimised (tune) or maximised (stress).

A seed whose run failed or diverged scores as the scenario's divergence bound (the error at
which a run is stopped as diverged, m): the worst an error metric can be, so a tune never
prefers it and a stress finds it. The rows are the engine's run rows (`data/runs.csv`), so any
trial's value can be recomputed from them (`seed_values`, `aggregate`).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from workbench.errors import UserError

AXES = ("x", "y", "z")
# metric -> the row column prefix (per axis) or the column itself
METRICS: dict[str, tuple[str, bool]] = {
    "rms_whole": ("rms_whole", True),
    "rms_steady": ("rms_steady", True),
    "max_err": ("max_err", True),
    "max_err_steady": ("max_err_steady", True),
    "effort": ("effort", False),
    "saturation": ("saturation", False),
}
AXIS_MODES = ("norm", "max", "x", "y", "z")
OVER_SEEDS = ("mean", "worst", "quantile")
OK_STATUSES = ("ok",)
OBJECTIVE_KEYS = ("metric", "axes", "over_seeds", "quantile")


@dataclass(frozen=True)
class Objective:
    """`metric` combined over `axes` (norm: sqrt of the sum of squares; max; one axis), then
    over the seeds (`over_seeds`: mean, worst seed, or the `quantile` q of the seeds).
    `maximize` is the stress direction (the worst seed is then the largest value)."""

    metric: str = "rms_steady"
    axes: str = "norm"
    over_seeds: str = "mean"
    quantile: float = 0.9
    maximize: bool = False

    @property
    def direction(self) -> str:
        return "maximize" if self.maximize else "minimize"

    def label(self) -> str:
        over = f"q{self.quantile:g}" if self.over_seeds == "quantile" else self.over_seeds
        return f"{self.metric} ({self.axes} of the axes, {over} over seeds)"

    def seed_value(self, row: Mapping[str, Any], penalty: float) -> float:
        """One seed's score: `penalty` for a run that did not finish ok."""
        if row.get("status") not in OK_STATUSES:
            return penalty
        column, per_axis = METRICS[self.metric]
        if not per_axis:
            v = _num(row.get(column))
        else:
            values = [_num(row.get(f"{column}_{a}")) for a in AXES]
            if self.axes in VECTOR_AXES:
                v = values[VECTOR_AXES[self.axes]]
            elif self.axes == "max":
                v = max(values)
            else:
                v = math.sqrt(sum(x * x for x in values))
        return penalty if not math.isfinite(v) else v

    def aggregate(self, values: Sequence[float]) -> float:
        """The seeds' scores in one number (the trial's value)."""
        arr = np.asarray(values, float)
        if arr.size == 0:
            return math.nan
        if self.over_seeds == "mean":
            return float(np.mean(arr))
        if self.over_seeds == "worst":
            return float(np.max(arr))  # errors: the worst seed is the largest, either way
        return float(np.quantile(arr, self.quantile))

    def as_dict(self) -> dict[str, Any]:
        return {
            "metric": self.metric,
            "axes": self.axes,
            "over_seeds": self.over_seeds,
            "quantile": self.quantile,
            "direction": self.direction,
            "label": self.label(),
        }


VECTOR_AXES = {"x": 0, "y": 1, "z": 2}


def _num(v: Any) -> float:
    try:
        return float(v)
    except (TypeError, ValueError):
        return math.nan


def parse_objective(
    table: Any, where: str, fail: Callable[[str], UserError], *, maximize: bool
) -> Objective:
    """`objective = { metric = "rms_steady", axes = "norm", over_seeds = "mean" }` (every key
    optional; `quantile = 0.9` with `over_seeds = "quantile"`)."""
    if table is None:
        table = {}
    if isinstance(table, str):
        table = {"metric": table}
    if not isinstance(table, Mapping):
        raise fail(f'{where} = {table!r}: expected a table such as {{ metric = "rms_steady" }}')
    unknown = sorted(set(table) - set(OBJECTIVE_KEYS))
    if unknown:
        raise fail(f"{where} {unknown[0]}: unknown key; allowed: {', '.join(OBJECTIVE_KEYS)}")
    metric = table.get("metric", "max_err_steady" if maximize else "rms_steady")
    if metric not in METRICS:
        raise fail(f"{where} metric = {metric!r}: allowed {', '.join(METRICS)}")
    axes = table.get("axes", "norm")
    if axes not in AXIS_MODES:
        raise fail(f"{where} axes = {axes!r}: allowed {', '.join(AXIS_MODES)}")
    over = table.get("over_seeds", "worst" if maximize else "mean")
    if over not in OVER_SEEDS:
        raise fail(f"{where} over_seeds = {over!r}: allowed {', '.join(OVER_SEEDS)}")
    q = table.get("quantile", 0.9)
    if isinstance(q, bool) or not isinstance(q, int | float) or not 0 <= q <= 1:
        raise fail(f"{where} quantile = {q!r}: allowed a number in [0, 1]")
    if "quantile" in table and over != "quantile":
        raise fail(f'{where} quantile: only with over_seeds = "quantile"')
    return Objective(str(metric), str(axes), str(over), float(q), maximize)


def trial_value(
    objective: Objective, rows: Sequence[Mapping[str, Any]], penalty: float
) -> tuple[float, list[float]]:
    """The trial's value and each seed's score, from its runs' rows (in seed order)."""
    values = [objective.seed_value(r, penalty) for r in rows]
    return objective.aggregate(values), values
