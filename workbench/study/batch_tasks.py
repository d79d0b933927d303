"""Batched Monte Carlo in a study: the seeds of one cell run as one batch task.

`group_tasks` turns the unique runs of a study into units: a `BatchTask` holds up to
`batch_seeds(n_steps)` tasks of one controller spec whose controller supports the batch protocol
(`workbench.sim.batch.can_batch`) on scenarios that can share a batch (the same scenario, or
scenarios that differ only in the plant's scalings: `workbench.sim.batch.lane_key`, so the
cells of an added-mass or drag sweep are one batch); every other task stays a `RunTask`.
`run_unit` runs either and returns the per-task results `run_task` would return (row + small
trace), so run ids, the results cache and the report do not change. A seed's numbers do not
depend on its batch (workbench.sim.batch), so batching is only a matter of speed.

Not batched: runs with a step budget, and controllers without a batch (a researcher's
single-seed class, the MPC, a law whose estimator has no batch version, a yaw plant); the
reason for each such cell is handed back (`group_tasks(..., per_seed=...)`), so the fallback
to per-seed runs is stated, not silent.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

from workbench.sim.batch import can_batch, lane_key, run_batch
from workbench.sim.metrics import batch_metrics
from workbench.sim.registry import BUILTINS, controller_entries, make_controller
from workbench.study.results import downsample_traces
from workbench.study.tasks import (
    RunTask,
    deadline_failure,
    failed_result,
    run_task,
    task_result,
)

# A batch's logs grow with seeds x steps: 100 seeds of a 100-s run (10,000 steps) keep ~150 MB.
# Shorter runs take more seeds per batch at the same memory, and each step's Python work is
# shared by more seeds; MAX_BATCH caps it so a big study still makes units to spread.
BATCH_SEED_STEPS = 1_000_000
MAX_BATCH = 2000


def batch_seeds(n_steps: int) -> int:
    """Seeds per batch task for runs of `n_steps` steps: the log budget, 1..MAX_BATCH."""
    return max(1, min(MAX_BATCH, BATCH_SEED_STEPS // max(1, n_steps)))


@dataclass(frozen=True)
class BatchTask:
    """Runs of one scenario x controller spec on several seeds (picklable, as RunTask)."""

    tasks: tuple[RunTask, ...]


def _controller(task: RunTask, entries: dict[str, Any] | None) -> Any:
    """A controller of the task's spec (to ask whether it batches), or None if none builds."""
    if entries is None:
        return None
    try:
        return make_controller(task.spec, entries)
    except Exception:  # noqa: BLE001 - run_task reports the construction failure
        return None


def _refusal(task: RunTask, ctrl: Any) -> str | None:
    """None if the task's cell can batch, else why not ('' when the reason is the user's own
    choice, a step budget, or the controller fails to build: reported by its runs)."""
    if task.step_budget_s is not None or ctrl is None:
        return ""
    if can_batch(task.scenario, ctrl, task.step_budget_s):
        return None
    return why_per_seed(task.scenario, ctrl)


def why_per_seed(scenario: Any, ctrl: Any) -> str:
    """A sentence on why this controller runs per seed here (it does not batch)."""
    if scenario.plant_vehicle().has_yaw:
        return "the plant has a yaw model (the batched plant has none)"
    if not callable(getattr(ctrl, "step_batch", None)):
        return "the controller has no batch version"
    reason = getattr(ctrl, "batch_unsupported", None)
    text = reason() if callable(reason) else ""
    if text:
        return text
    if callable(getattr(ctrl, "info", None)) and not callable(getattr(ctrl, "info_batch", None)):
        return "its info() has no batch version (info_batch)"
    return "the controller declines to batch (batch_supported() is False)"


def group_tasks(
    tasks: Sequence[RunTask],
    max_batch: int | None = None,
    per_seed: dict[str, str] | None = None,
) -> list[RunTask | BatchTask]:
    """Units in first-mention order: batches of one (lane key, spec), the rest as they are.
    `max_batch`: seeds per batch (default: `batch_seeds` of the runs' length). `per_seed` (if
    given) receives, per controller label, why its cells run per seed."""
    groups: dict[tuple, list[RunTask]] = {}
    units: list[Any] = []
    verdict: dict[tuple, bool] = {}
    lanes: dict[str, str] = {}  # scenario digest -> lane key
    # found once per study, not per cell: the registry, and one controller per spec
    registries: dict[tuple[str, ...], Any] = {}
    controllers: dict[tuple, Any] = {}
    for task in tasks:
        digest = task.scenario.digest()
        cell = (digest, task.spec.key(), task.sources, task.step_budget_s)
        if cell not in verdict:
            if task.sources not in registries:
                try:
                    registries[task.sources] = controller_entries(list(task.sources))
                except Exception:  # noqa: BLE001 - run_task reports the failure per run
                    registries[task.sources] = None
            spec = (task.spec.key(), task.sources)
            if spec not in controllers:
                controllers[spec] = _controller(task, registries[task.sources])
            refusal = _refusal(task, controllers[spec])
            verdict[cell] = refusal is None
            if refusal and per_seed is not None:
                per_seed.setdefault(task.spec.display, refusal)
        if not verdict[cell]:
            units.append(task)
            continue
        if digest not in lanes:
            lanes[digest] = lane_key(task.scenario)
        key = (lanes[digest], *cell[1:])
        if key not in groups:
            groups[key] = []
            units.append(key)  # placeholder: the group's batches go where it first appears
        groups[key].append(task)
    out: list[RunTask | BatchTask] = []
    for unit in units:
        if isinstance(unit, RunTask):
            out.append(unit)
            continue
        members = groups[unit]
        size = max_batch or batch_seeds(members[0].scenario.n_steps)
        for part in split_evenly(members, -(-len(members) // size)):
            out.append(part[0] if len(part) == 1 else BatchTask(part))
    return out


def split_evenly(tasks: Sequence[RunTask], parts: int) -> list[tuple[RunTask, ...]]:
    """`tasks` in `parts` contiguous parts whose sizes differ by at most one: the workers that
    share a group's batches finish together (150 seeds in batches of at most 100 are 75 + 75,
    not 100 + 50). A seed's numbers do not depend on its batch."""
    parts = max(1, min(parts, len(tasks)))
    size, extra = divmod(len(tasks), parts)
    out, start = [], 0
    for i in range(parts):
        end = start + size + (1 if i < extra else 0)
        out.append(tuple(tasks[start:end]))
        start = end
    return out


def run_unit(unit: RunTask | BatchTask) -> list[dict[str, Any]]:
    """The results of a unit's tasks, in its order, each as `run_task` gives it."""
    if isinstance(unit, RunTask):
        return [run_task(unit)]
    first = unit.tasks[0]
    try:
        entries = controller_entries(list(first.sources))
        traces = run_batch(
            [t.scenario for t in unit.tasks],
            lambda: make_controller(first.spec, entries),
            [t.seed for t in unit.tasks],
        )
    except Exception:  # noqa: BLE001 - per task, each failure is reported as run_task does
        return [run_task(t) for t in unit.tasks]
    rows = batch_metrics(traces)  # = run_metrics of each, in one pass over the batch
    kept = [tr for t, tr in zip(unit.tasks, traces, strict=True) if t.traced]
    smalls = iter(downsample_traces(kept))  # = downsample_trace of each, in one pass
    return [
        task_result(t, tr, m, next(smalls) if t.traced else None)
        for t, tr, m in zip(unit.tasks, traces, rows, strict=True)
    ]


def unit_size(unit: RunTask | BatchTask) -> int:
    return 1 if isinstance(unit, RunTask) else len(unit.tasks)


def unit_timed_out(unit: RunTask | BatchTask, deadline_s: float) -> list[dict[str, Any]]:
    """The results of a unit whose worker was killed past its deadline: every run failed."""
    tasks = (unit,) if isinstance(unit, RunTask) else unit.tasks
    return [deadline_failure(t, deadline_s) for t in tasks]


def unit_died(unit: RunTask | BatchTask, reason: str) -> list[dict[str, Any]]:
    """The results of a unit whose worker process died while running it (found alone in its
    pool, see workbench.study.executor): every run failed, with the reason."""
    tasks = (unit,) if isinstance(unit, RunTask) else unit.tasks
    return [failed_result(t, reason) for t in tasks]


def unit_needs_process(unit: RunTask | BatchTask) -> bool:
    """Whether a unit runs a controller that is not built-in (a file, a plug-in): at --jobs 1
    it runs in a worker process, so if it ends its process or hangs where no signal reaches,
    its runs fail and the study goes on. Built-in controllers run in the main process."""
    task = unit if isinstance(unit, RunTask) else unit.tasks[0]
    return task.spec.name not in BUILTINS
