"""The one study engine: `run_engine` runs the cells of any study with one `RunSettings`.

`compare`, `study`, the Python API and every later kind of study call `run_engine` with the
studies to run (a `Job`) and the settings (`workbench.study.settings.run_settings`, the one
place where a flag is checked). Flow, all under the output directory's writer lock
(`workbench.study.outdir`): claim the directory (never replace another report) -> check every
controller spec once (bad options are user errors before any run) -> the unique runs of all
cells (`plan_tasks`: one run per scenario digest x spec key x seed x step budget) -> rows
reused from the resume cache (one query) -> the rest on the executor, each unit's results saved
in one transaction as it arrives -> the serial timing pass on the timed cells -> the report's
runs and manifest in the results database (`data/results.sqlite`, exported to data/runs.csv)
-> the caller's `render` (the report layer's job) -> cached rows of other code versions pruned.
"""

from __future__ import annotations

import dataclasses
import functools
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from workbench.errors import UserError
from workbench.study.base import Study, study_to_dict
from workbench.study.batch_tasks import (
    group_tasks,
    run_unit,
    unit_died,
    unit_needs_process,
    unit_size,
    unit_timed_out,
)
from workbench.study.controller_version import code_version_of
from workbench.study.executor import Executor, ExecutorError, make_executor
from workbench.study.experiment_manifest import experiment_to_dict
from workbench.study.experiments import Experiment, Plan
from workbench.study.manifest_tables import controllers_table, limits_table, scenarios_table
from workbench.study.outdir import Owner, check_claim, claim, writer_lock
from workbench.study.provenance import provenance
from workbench.study.results import ResultStore, code_version
from workbench.study.row_table import OrderedRows, RowTable
from workbench.study.settings import CONFIRM_RUNS, RunSettings
from workbench.study.spec_checks import check_specs
from workbench.study.store.space import on_full_disk
from workbench.study.store.sql import ABSENT
from workbench.study.tasks import RunTask, plan_tasks
from workbench.study.timing import run_timing


class RunsInterrupted(ExecutorError):
    """The executor broke mid-way; `saved` finished runs are in the resume cache."""

    def __init__(self, message: str, saved: int) -> None:
        super().__init__(message)
        self.saved = saved


@dataclass
class Outcome:
    """What the engine ran: the tasks in their fixed order and one row per task (by run id,
    kept by column: `workbench.study.row_table`)."""

    experiments: list[Experiment]
    in_force: dict[str, dict[str, Any]]
    tasks: list[RunTask]
    rows: RowTable = field(default_factory=RowTable)
    reused: int = 0
    per_seed: dict[str, str] = field(default_factory=dict)  # label -> why it did not batch
    version: str = ""
    wall_s: float = 0.0  # the accuracy runs
    timing_s: float = 0.0  # the serial timing pass (0 when reused from --resume or skipped)
    # commit and dirty flag as the runs started: the run itself rewrites tracked report files
    provenance: dict[str, Any] = field(default_factory=dict)

    def ordered_rows(self) -> OrderedRows:
        """The rows in task order, each built as it is read (never all at once)."""
        return self.rows.ordered(t.run_id for t in self.tasks)


class Progress:
    """What the engine reports while it runs (the CLI passes a progress bar)."""

    def update(self, n: int) -> None: ...

    def close(self) -> None: ...


def run_cells(
    studies: Sequence[Study],
    plan: Plan,
    entries: dict[str, Any],
    *,
    store: ResultStore,
    executor: Executor,
    version: str,
    sources: tuple[str, ...] = (),
    step_budget_s: float | None = None,
    deadline_s: float | None = None,
    resume: bool = False,
    progress: Callable[[int], Progress | None] | None = None,
    timing_reps: int | None = None,
    batch: bool = True,
    admit: Callable[[list[RunTask], int], None] | None = None,
) -> tuple[list[Study], Outcome]:
    """Run every cell of the studies; returns the studies (cells marked unavailable where a
    backend cannot be built) and the outcome. Raises RunsInterrupted if the executor breaks.
    `admit(todo, reused)` sees the runs to simulate before the first starts (and may refuse).

    `timing_reps`: repetitions of the serial timing pass after the accuracy runs (None: no pass,
    and any older timing document is removed, so no stale compute time is shown). `batch`: run
    the seeds of a cell whose controller has a batch version together (same rows)."""
    start = time.perf_counter()
    experiments = [e for s in studies for e in s.experiments]
    experiments, in_force = check_specs(experiments, entries, plan)
    by_name = {e.name: e for e in experiments}
    studies = [
        dataclasses.replace(s, experiments=tuple(by_name[e.name] for e in s.experiments))
        for s in studies
    ]
    tasks = plan_tasks(experiments, version, sources, step_budget_s, deadline_s)
    out = Outcome(experiments, in_force, tasks, version=version, provenance=provenance())
    todo = reuse_rows(store, tasks, out.rows, deadline_s) if resume else list(tasks)
    out.reused = len(out.rows)
    if admit is not None:
        admit(todo, out.reused)
    bar = progress(len(todo)) if progress is not None else None
    # the seeds of a cell as one batch where the controller allows; compute times come from the
    # serial timing pass, so no run needs to stay per seed for its clock
    units = group_tasks(todo, per_seed=out.per_seed) if batch else list(todo)
    try:
        for _, results in executor.imap(run_unit, units):
            for result in results:
                result["row"]["code_version"] = str(version)
                result["row"]["run_deadline_s"] = deadline_s
            with on_full_disk(store.path, lambda text: RunsInterrupted(text, len(out.rows))):
                store.save_results(results)  # one transaction per unit
            out.rows.extend([result["row"] for result in results])
            if bar is not None:
                bar.update(len(results))
    except ExecutorError as exc:
        raise RunsInterrupted(str(exc), len(out.rows)) from None
    finally:
        if bar is not None:
            bar.close()
    out.wall_s = time.perf_counter() - start
    with on_full_disk(store.path, lambda text: RunsInterrupted(text, len(out.rows))):
        run_timing_pass(out, store, sources, step_budget_s, timing_reps, resume)
    return studies, out


def reuse_rows(
    store: ResultStore, tasks: Sequence[RunTask], rows: RowTable, deadline_s: float | None
) -> list[RunTask]:
    """Put the stored rows the tasks can reuse into `rows` (in task order, read by column in
    one query: no row is built as a dict); returns the tasks that must run."""
    ids, columns = store.load_columns(t.run_id for t in tasks)
    traced = store.traced(t.run_id for t in tasks if t.traced)
    at = dict(zip(ids, range(len(ids)), strict=True))
    status, deadline = columns.get("status", []), columns.get("run_deadline_s", [])
    picked: list[int] = []
    todo = []
    for task in tasks:
        k = at.get(task.run_id)
        row = None if k is None else {"status": status[k], "run_deadline_s": deadline[k]}
        if reusable(row, deadline_s) and (not task.traced or task.run_id in traced):
            picked.append(k)  # type: ignore[arg-type]
        else:
            todo.append(task)
    kept = {name: [col[k] for k in picked] for name, col in columns.items()}
    rows.extend_columns([ids[k] for k in picked], kept, absent=ABSENT)
    return todo


def reusable(row: dict[str, Any] | None, deadline_s: float | None) -> bool:
    """A cached row is reused unless it failed under another run deadline: the deadline is
    not part of the run id (a longer one changes nothing for a run that finished), but a run
    stopped by a shorter deadline must run again. (The step budget is part of the run id.)"""
    if row is None:
        return False
    return row.get("status") != "failed" or row.get("run_deadline_s") == deadline_s


def run_version(code: str, step_budget_ms: float | None) -> str:
    """The version every run id hashes: the code version, and the per-step budget when one
    is set (a run failed by a budget must not be reused under another)."""
    return code if step_budget_ms is None else f"{code}+budget{step_budget_ms:g}ms"


def run_timing_pass(
    outcome: Outcome,
    store: ResultStore,
    sources: tuple[str, ...],
    step_budget_s: float | None,
    reps: int | None,
    resume: bool,
) -> None:
    """After the accuracy runs, in this process with no worker of ours running: the serial
    timing pass on the timed cells, the only source of the compute times a report quotes."""
    if reps is None:
        store.remove_timing()
        return
    doc = run_timing(
        store, outcome.experiments, outcome.rows, outcome.version, sources, step_budget_s,
        reps, resume,
    )  # fmt: skip
    outcome.timing_s = 0.0 if doc["meta"].get("reused") else float(doc["meta"]["wall_s"])


def write_results(
    store: ResultStore,
    studies: Sequence[Study],
    outcome: Outcome,
    entries: dict[str, Any],
    extra: dict[str, Any],
) -> None:
    """The report's runs and manifest (experiments, studies, controllers, scenarios and
    provenance, plus the caller's own parts, `extra`: settings, assumptions) in the database."""
    manifest = {
        "experiments": [experiment_to_dict(e, outcome.version) for e in outcome.experiments],
        "studies": [study_to_dict(s) for s in studies],
        "controllers": controllers_table(outcome.experiments, entries, outcome.in_force),
        "scenarios": scenarios_table(outcome.experiments),
        "actuator_limits": limits_table(outcome.experiments, entries),
        "provenance": outcome.provenance or provenance(),
        **extra,
    }
    rows = outcome.ordered_rows()
    store.write_report(rows, manifest, run_ids=rows.run_ids)


# --- the entry point ------------------------------------------------------------------------------


@dataclass(frozen=True)
class Job:
    """What to run: the studies (their cells), the plan they were built from, the controller
    registry, the controller files loaded by path (each one's source is part of its own runs'
    cache key: workbench.study.controller_version) and who the output directory will belong
    to."""

    studies: Sequence[Study]
    plan: Plan
    entries: dict[str, Any]
    owner: Owner
    sources: tuple[str, ...] = ()


def make_run_executor(settings: RunSettings) -> Executor:
    """The executor the settings ask for, with the run deadline enforced on every kind."""
    try:
        return make_executor(
            settings.executor,
            settings.jobs,
            settings.scheduler,
            on_timeout=functools.partial(unit_timed_out, deadline_s=settings.run_deadline_s),
            deadline_s=settings.run_deadline_s,
            size=unit_size,
            on_death=unit_died,
            isolate=unit_needs_process,
        )
    except ValueError as exc:
        raise UserError(str(exc)) from None


def run_engine(
    job: Job,
    settings: RunSettings,
    *,
    progress: Callable[[int], Progress | None] | None = None,
    notify: Callable[[str], None] | None = None,
    extra: Callable[[Outcome], dict[str, Any]] | None = None,
    render: Callable[[Path], Any] | None = None,
) -> tuple[list[Study], Outcome]:
    """Run every cell of the job's studies with the settings, write the results and let the
    caller render them, all under the output directory's writer lock. Raises UserError (the
    directory is someone else's or in use) before any run, RunsInterrupted if the executor
    breaks (the finished runs are saved)."""
    out = settings.out
    # the workbench's code in every run id, a plug-in's own source in its cells' ids only
    names = {c.spec.name for s in job.studies for e in s.experiments for c in e.cells}
    code = run_version(code_version(), settings.step_budget_ms)
    version = code_version_of(code, job.entries, names)
    check_claim(out, job.owner, force=settings.force)  # before the lock file is made
    with writer_lock(out):
        with on_full_disk(out, lambda text: RunsInterrupted(text, 0)):
            note = claim(out, job.owner, force=settings.force)
            store = ResultStore(out)
            store.remove_stale_temporaries()
            converted = store.upgrade()  # an output directory of the old layout, once
        if note and notify is not None:
            notify(note)
        if converted and notify is not None:
            notify(converted)
        executor = make_run_executor(settings)
        studies, outcome = run_cells(
            job.studies,
            job.plan,
            job.entries,
            store=store,
            executor=executor,
            version=version,
            sources=job.sources,
            step_budget_s=settings.step_budget_s,
            deadline_s=settings.run_deadline_s,
            resume=settings.resume,
            progress=progress,
            timing_reps=settings.timing_reps,
            batch=settings.batch,
            admit=functools.partial(admit_size, settings=settings, notify=notify),
        )
        with on_full_disk(out, lambda text: RunsInterrupted(text, len(outcome.rows))):
            parts = dict(extra(outcome)) if extra is not None else {}
            parts["settings"] = {
                **settings.as_manifest(),
                "seeds": len(job.plan.seeds),
                "seed_list": list(job.plan.seeds),
                "batched_runs": sum(1 for b in outcome.rows.column("batched") if b is True),
                "code_version": version,
                "runs": len(outcome.tasks),
                "reused": outcome.reused,
                "wall_s": outcome.wall_s,
                **parts.get("settings", {}),
            }
            write_results(store, studies, outcome, job.entries, parts)
            if render is not None:
                render(out)
            store.prune(version)
    return studies, outcome


def size_text(todo: Sequence[RunTask], reused: int) -> str:
    """How big the work is, before it starts: runs, and the simulated time they add up to."""
    simulated_h = sum(t.scenario.duration for t in todo) / 3600.0
    steps = sum(round(t.scenario.duration / t.scenario.T) for t in todo)
    return (
        f"{len(todo)} runs to simulate ({reused} reused): {simulated_h:.3g} simulated hours, "
        f"{steps:.3g} control steps"
    )


def admit_size(
    todo: list[RunTask],
    reused: int,
    *,
    settings: RunSettings,
    notify: Callable[[str], None] | None,
) -> None:
    """Say how big the work is; above CONFIRM_RUNS runs to simulate, start only with --yes
    (a typo in a seed count should not start a day of computing)."""
    text = size_text(todo, reused)
    if len(todo) > CONFIRM_RUNS and not settings.yes:
        raise UserError(
            f"{text}: more than {CONFIRM_RUNS} runs; give --yes (yes=True from Python) to start"
        )
    if notify is not None and len(todo) > CONFIRM_RUNS // 10:
        notify(text)


def all_failed(outcome: Outcome) -> list[str]:
    """Labels of the controllers every one of whose runs failed: a study or compare with such
    a controller answers nothing about it, so the command exits 1 (see docs/studies.md)."""
    by_label: dict[str, list[str]] = {}
    rows = outcome.rows
    for label, status in zip(rows.column("label"), rows.column("status"), strict=True):
        by_label.setdefault(str(label), []).append(str(status))
    return sorted(k for k, v in by_label.items() if v and all(s == "failed" for s in v))
