"""What every trial of a search shares: the file, the runner, the seeds, and the record of
each evaluated cell (its search, trial number, phase, point, seeds' scores and value)."""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

from workbench.sim.registry import ControllerSpec
from workbench.sim.scenario import Scenario
from workbench.study.experiments import Cell, shortened
from workbench.study.search.evaluate import TrialRunner
from workbench.study.search.objective import trial_value
from workbench.study.search.optuna_driver import Ask
from workbench.study.search.searchfile import SearchFile
from workbench.study.search.space import options_at, plain_point, scenario_data_at, split_point
from workbench.study.studyfile import ControllerEntry
from workbench.study.studyfile_scenarios import build_scenario


@dataclass
class TrialRecord:
    """One evaluated trial (or a confirmation cell): where it belongs, its point, its cell,
    its seeds' scores and its value."""

    search: str
    trial: int | None
    phase: str
    point: dict[str, Any]
    cell: Cell
    seed_values: list[float] = field(default_factory=list)
    value: float = float("nan")
    run_ids: list[str] = field(default_factory=list)

    def as_dict(self) -> dict[str, Any]:
        return {
            "search": self.search,
            "trial": self.trial,
            "phase": self.phase,
            "point": plain_point(self.point),
            "controller": self.cell.spec.display,
            "seeds": list(self.cell.seeds),
            "seed_values": self.seed_values,
            "value": self.value,
            "run_ids": self.run_ids,
            "scenario_digest": self.cell.scenario.digest(),
            "spec_key": self.cell.spec.key(),
        }


@dataclass
class SearchContext:
    """What every trial of one search needs: the file, the settings' quick mode and seeds,
    the runner, and every record so far (in order)."""

    file: SearchFile
    runner: TrialRunner
    quick: bool
    seeds: tuple[int, ...]
    heldout: tuple[int, ...]
    trials: int
    records: list[TrialRecord] = field(default_factory=list)
    _scenarios: dict[str, Scenario] = field(default_factory=dict)

    @property
    def penalty(self) -> float:
        return float(self.file.study.scenarios[0].scenario.divergence_bound)

    def scenario_at(self, fields: Mapping[str, Any]) -> Scenario:
        """The study's scenario with these fields set (shortened in quick mode)."""
        key = repr(sorted(plain_point(fields).items()))
        if key not in self._scenarios:
            entry = self.file.study.scenarios[0]
            data = scenario_data_at(entry.data, entry.scenario, fields)
            where = f"{self.file.path.name}: search point {plain_point(fields)}:"
            sc = build_scenario(data, entry.default_name, self.file.study.steady_start, where)
            self._scenarios[key] = shortened(sc) if self.quick else sc
        return self._scenarios[key]

    def cell_at(
        self,
        controller: ControllerEntry,
        point: Mapping[str, Any],
        seeds: Sequence[int],
        *,
        whole_scenario: bool = False,
        traced: bool = False,
        labels: Mapping[str, Any] | None = None,
    ) -> Cell:
        """The cell of one point: the controller's options and the scenario's fields set."""
        options, fields = split_point(point, whole_scenario)
        opts = dict(controller.spec.options)
        spec = ControllerSpec(controller.spec.name, options_at(opts, options), controller.label)
        base = {"scenario": self.file.study.scenarios[0].label, "controller": controller.label}
        return Cell(
            {**base, **(labels or {})},
            self.scenario_at(fields),
            spec,
            tuple(seeds),
            traced=traced,
        )

    def run(self, records: list[TrialRecord]) -> list[TrialRecord]:
        """Run the records' cells together and score them."""
        objective = self.file.search.objective
        all_rows = self.runner.evaluate([r.cell for r in records])
        for rec, rows in zip(records, all_rows, strict=True):
            rec.value, rec.seed_values = trial_value(objective, rows, self.penalty)
            rec.run_ids = [str(r["run_id"]) for r in rows]
        self.records += records
        return records

    def evaluator(self, make: Callable[[Ask], TrialRecord]) -> Callable[[list[Ask]], list[float]]:
        def evaluate(asks: list[Ask]) -> list[float]:
            return [r.value for r in self.run([make(a) for a in asks])]

        return evaluate
