"""One run as a picklable task, and the function a worker process runs for it."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from controllers.base import ControllerError
from workbench.sim.metrics import run_metrics
from workbench.sim.registry import ControllerSpec, controller_entries, make_controller
from workbench.sim.runner import run
from workbench.sim.scenario import Scenario
from workbench.sim.trace import Trace
from workbench.study.experiment_manifest import cell_run_ids
from workbench.study.experiments import Experiment
from workbench.study.results import downsample_trace


@dataclass(frozen=True)
class RunTask:
    """Everything a worker needs for one run (picklable: no controller objects)."""

    run_id: str
    scenario: Scenario
    spec: ControllerSpec
    seed: int
    traced: bool
    sources: tuple[str, ...]  # extra controller sources for the registry (file paths)
    step_budget_s: float | None = None
    deadline_s: float | None = None  # the whole run, enforced in the worker and by the executor


def run_task(task: RunTask) -> dict[str, Any]:
    """Run one task in any process: {"row": metrics row, "trace": small trace or None}.

    Never raises for a misbehaving controller: a constructor or runner exception becomes a
    failed row with the reason (the runner already handles reset/step failures itself).
    """
    base = _labels(task)
    try:
        controller = make_controller(task.spec, controller_entries(list(task.sources)))
    except Exception as exc:  # noqa: BLE001 - a broken controller is a result, not a crash
        why = str(exc) if isinstance(exc, ControllerError) else f"{type(exc).__name__}: {exc}"
        return _failed(base, task, f"construction failed: {why}")
    try:
        trace = run(
            task.scenario,
            controller,
            seed=task.seed,
            step_budget_s=task.step_budget_s,
            deadline_s=task.deadline_s,
        )
    except Exception as exc:  # noqa: BLE001 - built, then the run itself broke: not construction
        return _failed(base, task, f"the run stopped unexpectedly: {type(exc).__name__}: {exc}")
    return task_result(task, trace)


def _failed(base: dict[str, Any], task: RunTask, reason: str) -> dict[str, Any]:
    row = {**base, "controller": task.spec.name, "status": "failed", "reason": reason}
    row["fail_time"] = 0.0
    return {"row": row, "trace": None}


def deadline_failure(task: RunTask, deadline_s: float) -> dict[str, Any]:
    """The result of a run whose worker gave no answer by the deadline and was killed (a step
    stuck where no signal reaches it, e.g. inside compiled code)."""
    reason = f"no result within the run deadline {deadline_s:g} s: the worker was killed"
    return _failed(_labels(task), task, reason)


def failed_result(task: RunTask, reason: str) -> dict[str, Any]:
    """The result of a run that gave none, e.g. its worker process died: a failed row."""
    return _failed(_labels(task), task, reason)


def _labels(task: RunTask) -> dict[str, Any]:
    return {
        "run_id": task.run_id,
        "spec_key": task.spec.key(),
        "spec_name": task.spec.name,
        "label": task.spec.display,
        "scenario": task.scenario.name,
        "scenario_digest": task.scenario.digest(),
        "seed": task.seed,
    }


def task_result(
    task: RunTask,
    trace: Trace,
    metrics: dict[str, Any] | None = None,
    small: dict[str, Any] | None = None,
) -> dict[str, Any]:
    """What `run_task` returns for a task whose run produced `trace` (serial or batched);
    `metrics`: its `run_metrics` row if already computed (a batch computes them at once);
    `small`: its `downsample_trace` if already made (a batch makes them at once)."""
    row = run_metrics(trace) if metrics is None else metrics
    row.update(_labels(task))
    row["fail_step"] = trace.fail_step
    row["fail_time"] = trace.fail_time
    if not task.traced:
        return {"row": row, "trace": None}
    return {"row": row, "trace": downsample_trace(trace) if small is None else small}


def plan_tasks(
    experiments: list[Experiment],
    version: str,
    sources: tuple[str, ...],
    step_budget_s: float | None,
    deadline_s: float | None = None,
) -> list[RunTask]:
    """The unique runs of all experiments, in a fixed order (first mention)."""
    tasks: dict[str, RunTask] = {}
    for exp in experiments:
        for cell in exp.cells:
            if cell.unavailable:
                continue
            for i, (seed, rid) in enumerate(
                zip(cell.seeds, cell_run_ids(cell, version), strict=True)
            ):
                traced = cell.traced and (i == 0 or cell.trace_all)
                old = tasks.get(rid)
                if old is None or (traced and not old.traced):
                    tasks[rid] = RunTask(
                        rid,
                        cell.scenario,
                        cell.spec,
                        seed,
                        traced or (old is not None and old.traced),
                        sources,
                        step_budget_s,
                        deadline_s,
                    )
    return list(tasks.values())
