"""What a study file may hold (its keys, metrics and limits) and what reading it gives: the
validated `StudyFile` with its scenario and controller entries, and the one error type."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

from workbench.errors import UserError
from workbench.sim.registry import ControllerSpec
from workbench.sim.scenario import Scenario
from workbench.study.metric_registry import BUILTINS, DEFAULT_METRICS, Metric
from workbench.study.sweeps import ESTIMATOR_OPTIONS, Sweep

# the built-in metrics (workbench.study.metric_registry: unit, direction, per axis, source);
# a study may also name path.py:function or an installed metric (entry points)
METRICS: dict[str, Metric] = BUILTINS
MAX_SEEDS = 100_000
MAX_CELLS = 20000

TOP_KEYS = {
    "title": "study title (text, required)",
    "description": "a paragraph shown under the title (text)",
    "seeds": f"a count 1..{MAX_SEEDS} (seeds 0..n-1) or a list of distinct seeds >= 0",
    "baseline": "the controller label every other controller is compared with, per seed",
    "metrics": f"list of: {', '.join(METRICS)}, path.py:function or an installed metric "
    f"(default: {', '.join(DEFAULT_METRICS)})",
    "steady_start": "start of the steady-state RMS window in s, for every scenario",
    "tau_max": "one thrust limit in N for the plant and every controller: each scenario's "
    "tau_max and the tau_limit option of a controller that has one (the MPC)",
    "scenario": "[[scenario]] entries: label, and name or base + scenario fields",
    "controller": "[[controller]] entries: label, name, options, estimator_options",
    "sweep": "[[sweep]] entries: field, values (their cartesian product)",
}
CONTROLLER_ORDER = ("label", "name", "options", ESTIMATOR_OPTIONS)
CONTROLLER_KEYS = set(CONTROLLER_ORDER)
SWEEP_KEYS = {"field", "values"}


class StudyError(UserError):
    """A bad study file: one line naming the file, the key, the value and what is allowed."""


@dataclass(frozen=True)
class ScenarioEntry:
    label: str
    data: dict[str, Any]  # scenario data as scenario_from_dict reads it
    default_name: str
    scenario: Scenario  # as built from `data` (before sweeps)


@dataclass(frozen=True)
class ControllerEntry:
    label: str
    spec: ControllerSpec


@dataclass(frozen=True)
class StudyFile:
    """The validated file; `cells()` expands it (quick mode, seeds override)."""

    path: Path
    title: str
    description: str
    seeds: tuple[int, ...]
    baseline: str
    metrics: tuple[str, ...]  # metric names, in the file's order
    steady_start: float | None
    scenarios: tuple[ScenarioEntry, ...]
    controllers: tuple[ControllerEntry, ...]
    sweeps: tuple[Sweep, ...]
    sources: tuple[str, ...]  # controller files (absolute path:Class), for the registry
    # (name, spec) of each metric that is not built-in: an absolute path.py:function or an
    # entry point name, so a report re-rendered later loads the same function
    metric_specs: tuple[tuple[str, str], ...] = ()

    @property
    def name(self) -> str:
        return self.path.stem
