"""Evaluating trials through the engine's parts: a trial is a set of cells (scenario x
controller spec x seeds), run as the engine runs any cells.

Each batch of trials becomes the engine's tasks (`plan_tasks`: one run per scenario digest x
spec key x seed, so a run two trials share is simulated once), the runs already saved are
reused (with `--resume`, from the results database; always, within one search), the rest are
grouped into batched units where the controller allows (`group_tasks`) and run on the
executor, each unit's results saved in one transaction as it arrives (`ResultStore`), so a
killed search keeps every finished run and a resumed one simulates none of them again.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

from controllers.base import ControllerError
from workbench.study.batch_tasks import group_tasks, run_unit
from workbench.study.engine import RunsInterrupted, reusable
from workbench.study.executor import Executor, ExecutorError
from workbench.study.experiments import Cell, Experiment, Plan
from workbench.study.results import ResultStore
from workbench.study.spec_checks import check_specs
from workbench.study.tasks import RunTask, plan_tasks

# the columns of data/runs.csv that say which search, trial and phase first ran a run
TRIAL_COLUMNS = ("search", "trial", "phase")


@dataclass
class TrialRunner:
    """Runs the cells of trials; keeps every row it has seen (by run id) and every cell."""

    store: ResultStore
    executor: Executor
    version: str
    entries: dict[str, Any]
    sources: tuple[str, ...] = ()
    deadline_s: float | None = None
    step_budget_s: float | None = None
    resume: bool = False
    batch: bool = True
    rows: dict[str, dict[str, Any]] = field(default_factory=dict)
    in_force: dict[str, dict[str, Any]] = field(default_factory=dict)
    per_seed: dict[str, str] = field(default_factory=dict)
    reused: int = 0
    simulated: int = 0
    run_s: float = 0.0  # wall time in the executor (the trials' runs)
    tasks: dict[str, RunTask] = field(default_factory=dict)
    traced_ids: set[str] = field(default_factory=set)  # runs whose trace is saved

    def run_ids(self, cell: Cell) -> list[str]:
        return [t.run_id for t in self._plan([cell])]

    def _plan(self, cells: Sequence[Cell]) -> list[RunTask]:
        return plan_tasks(
            [_experiment(cells)], self.version, self.sources, self.step_budget_s, self.deadline_s
        )

    def _check(self, cells: Sequence[Cell]) -> None:
        new = [c for c in cells if c.spec.key() not in self.in_force]
        if not new:
            return
        try:
            self.in_force.update(check_specs([_experiment(new)], self.entries, Plan())[1])
        except ControllerError:  # one spec does not build: find which, the others still run
            for cell in new:
                try:
                    found = check_specs([_experiment([cell])], self.entries, Plan())[1]
                except ControllerError as exc:  # a point that does not build: its runs fail
                    found = {cell.spec.key(): {"error": str(exc)}}
                self.in_force.update(found)

    def evaluate(self, cells: Sequence[Cell]) -> list[list[dict[str, Any]]]:
        """The rows of each cell's runs, in its seeds' order (a failed row for a run that
        gave none). Raises RunsInterrupted if the executor breaks (finished runs saved)."""
        self._check(cells)
        per_cell = [self._plan([c]) for c in cells]
        todo: dict[str, RunTask] = {}
        marks: dict[str, dict[str, Any]] = {}  # run id -> the first cell's search labels
        for cell, tasks in zip(cells, per_cell, strict=True):
            for t in tasks:
                marks.setdefault(t.run_id, {k: cell.labels.get(k) for k in TRIAL_COLUMNS})
                self.tasks.setdefault(t.run_id, t)
                if t.run_id not in self.rows or (t.traced and t.run_id not in self.traced_ids):
                    old = todo.get(t.run_id)
                    if old is None or (t.traced and not old.traced):
                        todo[t.run_id] = t
        if self.resume and todo:
            cached = self.store.load_rows(todo)
            traced = self.store.traced(r for r, t in todo.items() if t.traced)
            for rid, row in cached.items():
                if reusable(row, self.deadline_s) and (not todo[rid].traced or rid in traced):
                    self.rows[rid] = row
                    if rid in traced:
                        self.traced_ids.add(rid)
                    self.reused += 1
                    del todo[rid]
        start = time.perf_counter()
        units = group_tasks(list(todo.values()), per_seed=self.per_seed) if self.batch else []
        units = units or list(todo.values())
        try:
            for _, results in self.executor.imap(run_unit, units):
                for result in results:
                    rid = result["row"]["run_id"]
                    old = self.rows.get(rid)  # a run again for its trace keeps its trial
                    result["row"].update(
                        {k: old.get(k) for k in TRIAL_COLUMNS} if old else marks[rid]
                    )
                    result["row"]["code_version"] = self.version
                    result["row"]["run_deadline_s"] = self.deadline_s
                self.store.save_results(results)
                for result in results:
                    self.rows[result["row"]["run_id"]] = result["row"]
                    if result.get("trace") is not None:
                        self.traced_ids.add(result["row"]["run_id"])
                self.simulated += len(results)
        except ExecutorError as exc:
            raise RunsInterrupted(str(exc), len(self.rows)) from None
        self.run_s += time.perf_counter() - start
        return [[self.rows[t.run_id] for t in tasks] for tasks in per_cell]


def _experiment(cells: Sequence[Cell]) -> Experiment:
    return Experiment("search", "", "", "study", tuple(cells), part="study", verdict=False)
