"""Running a search: the output directory's owner check and writer lock, the results database,
the executor, the trials (`tune` or `stress`), then the report's runs and manifest.

The same steps as the engine's `run_engine` (workbench.study.engine), with the trials in
between: rounds of trials asked of optuna (`optuna_driver.run_rounds`), each round's cells run
through the engine's parts (`evaluate.TrialRunner`), every run saved as it finishes. The
report's runs are every run of every trial, each with its search, trial number and phase
(columns `search`, `trial`, `phase` of data/runs.csv); the search's own story (history,
best point, confirmation or worst case) is the study's `meta`, drawn by the report section
`search` (workbench.report.sections.search).
"""

from __future__ import annotations

import dataclasses
import json
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from workbench.sim.registry import controller_entries
from workbench.study.assumptions import study_assumptions
from workbench.study.base import Study
from workbench.study.controller_version import code_version_of
from workbench.study.engine import Outcome, make_run_executor, run_version, write_results
from workbench.study.experiments import Experiment
from workbench.study.outdir import Owner, check_claim, claim, writer_lock
from workbench.study.provenance import provenance
from workbench.study.results import ResultStore, code_version
from workbench.study.row_table import RowTable
from workbench.study.search import stress, tune
from workbench.study.search.context import SearchContext
from workbench.study.search.evaluate import TrialRunner
from workbench.study.search.optuna_driver import Searched, open_studies, run_rounds
from workbench.study.search.pool import SearchPool
from workbench.study.search.searchfile import SearchFile
from workbench.study.settings import RunSettings

# use -> its module: `searched(ctx)`, `evaluator(ctx)`, `conclude(ctx, studies)`
USES = {"tune": tune, "stress": stress}
QUICK_TRIALS = 6  # --quick: at most this many trials per searched study
QUICK_SEEDS = 2


@dataclass
class SearchRun:
    """What a search ran: the file, its study (cells, meta) and the engine's outcome."""

    file: SearchFile
    study: Study
    outcome: Outcome
    out: Path


def search_owner(file: SearchFile, from_dict: bool) -> Owner:
    identity = f"python:{file.study.title}" if from_dict else str(file.path.resolve())
    return Owner("study", identity, file.study.title)


def make_executor(settings: RunSettings) -> Any:
    """A pool kept for the whole search (local), or the engine's executor (Dask)."""
    from workbench.study.batch_tasks import unit_needs_process, unit_size

    fallback = make_run_executor(settings)
    if settings.executor != "local":
        return fallback
    import os

    jobs = settings.jobs or os.cpu_count() or 1
    return SearchPool(
        jobs, fallback, deadline_s=settings.run_deadline_s, size=unit_size,
        isolate=unit_needs_process,
    )  # fmt: skip


def execute_search(
    file: SearchFile,
    settings: RunSettings,
    *,
    from_dict: bool = False,
    notify: Callable[[str], None] | None = None,
    on_round: Callable[[int], None] | None = None,
    render: Callable[[Path], Any] | None = None,
) -> SearchRun:
    """Run the search of a study file into `settings.out` (resumable with settings.resume)."""
    # no serial timing pass: a search scores accuracy; compute times belong to a study's pass
    settings = dataclasses.replace(settings, timing_reps=None)
    out = settings.out
    owner = search_owner(file, from_dict)
    study_file = file.study
    entries = controller_entries(list(study_file.sources))
    # as in the engine: the workbench's code in every trial's run ids, a plug-in's own source in
    # its own trials' only, so editing one plug-in reruns just its trials on --resume
    code = run_version(code_version(), settings.step_budget_ms)
    version = code_version_of(code, entries, (c.spec.name for c in study_file.controllers))
    start = time.perf_counter()
    check_claim(out, owner, force=settings.force)
    with writer_lock(out):
        note = claim(out, owner, force=settings.force)
        if note and notify is not None:
            notify(note)
        store = ResultStore(out)
        store.remove_stale_temporaries()
        store.upgrade()
        store.remove_timing()  # an earlier study's timing document is not this search's
        executor = make_executor(settings)
        runner = TrialRunner(
            store, executor, version, entries, study_file.sources,
            deadline_s=settings.run_deadline_s, step_budget_s=settings.step_budget_s,
            resume=settings.resume, batch=settings.batch,
        )  # fmt: skip
        spec = file.search
        seeds = spec.seeds
        if settings.seeds is not None:
            seeds = tuple(range(settings.seeds))
        heldout = spec.heldout_seeds
        trials = spec.trials
        if settings.quick:
            seeds, heldout = seeds[:QUICK_SEEDS], heldout[:QUICK_SEEDS]
            trials = min(trials, QUICK_TRIALS)
        if set(seeds) & set(heldout):
            from workbench.errors import UserError

            raise UserError(
                f"--seeds {len(seeds)}: the training seeds would overlap the held-out seeds "
                f"{list(heldout)}; give fewer seeds or a later heldout_seeds list"
            )
        ctx = SearchContext(file, runner, settings.quick, seeds, heldout, trials)
        use = USES[spec.use]
        searched = use.searched(ctx)
        signature = json.dumps(
            {**spec.as_dict(), "seeds": list(seeds), "heldout_seeds": list(heldout),
             "trials": None, "quick": settings.quick,
             "scenario": study_file.scenarios[0].scenario.digest(),
             "controllers": [c.spec.key() for c in study_file.controllers]},
            sort_keys=True, default=repr,
        )  # fmt: skip
        trial_store = open_studies(out, searched, resume=settings.resume, signature=signature)
        try:
            search_s = run_rounds(
                searched, trial_store, trials, spec.per_round, use.evaluator(ctx), on_round
            )
            trials_s = ctx.runner.run_s
            meta = use.conclude(ctx, searched)
        finally:
            trial_store.close()
            if isinstance(executor, SearchPool):
                executor.close()
        meta.update(common_meta(ctx, searched, settings, time.perf_counter() - start))
        meta.update(search_s=search_s, trials_s=trials_s)
        study, outcome = outcome_of(ctx, meta, version)
        write_results(
            store,
            [study],
            outcome,
            entries,
            {
                "assumptions": study_assumptions(runner.in_force),
                "settings": {
                    **settings.as_manifest(),
                    "seeds": len(seeds),
                    "seed_list": list(seeds),
                    "code_version": version,
                    "runs": len(outcome.tasks),
                    "reused": runner.reused,
                    "wall_s": outcome.wall_s,
                    "study_file": str(file.path),
                    "search_sampler": spec.sampler,
                    "search_sampler_seed": spec.sampler_seed,
                },
            },
        )
        if render is not None:
            render(out)
        store.prune(version)
    return SearchRun(file, study, outcome, out)


def common_meta(
    ctx: SearchContext, searched: Sequence[Searched], settings: RunSettings, wall_s: float
) -> dict[str, Any]:
    from workbench.study.search.importance import importances
    from workbench.study.search.optuna_driver import history

    spec = ctx.file.search
    return {
        "file": ctx.file.path.name,
        "search": {**spec.as_dict(), "trials": ctx.trials},
        "seeds": list(ctx.seeds),
        "heldout_seeds": list(ctx.heldout),
        "quick": settings.quick,
        "studies": [
            {
                "name": s.name,
                "history": (h := history(s)),
                "importance": importances(h, s.space),
            }
            for s in searched
        ],
        "simulated": ctx.runner.simulated,
        "reused": ctx.runner.reused,
        "run_s": ctx.runner.run_s,
        "wall_s": wall_s,
        "per_seed": dict(ctx.runner.per_seed),
        "penalty": ctx.penalty,
    }


def outcome_of(ctx: SearchContext, meta: dict[str, Any], version: str) -> tuple[Study, Outcome]:
    """The study (one experiment holding every record's cell) and the outcome whose rows carry
    each run's search, trial number and phase (its first mention)."""
    cells = tuple(r.cell for r in ctx.records)
    name = ctx.file.study.name
    exp = Experiment(
        name=f"search_{name}", title=ctx.file.study.title, paper_ref="", kind="study",
        cells=cells, part="study", verdict=False,
    )  # fmt: skip
    meta["records"] = [r.as_dict() for r in ctx.records]
    study = Study(name, ctx.file.study.title, "search", (exp,), ctx.file.study.description, meta)
    runner = ctx.runner
    rows = RowTable()  # the engine's outcome keeps its rows by column
    tasks = []
    for rec in ctx.records:
        for rid in rec.run_ids:
            if rid in rows:
                continue
            rows[rid] = runner.rows[rid]
            tasks.append(runner.tasks[rid])
    outcome = Outcome(
        experiments=[exp], in_force=runner.in_force, tasks=tasks, rows=rows,
        reused=runner.reused, per_seed=runner.per_seed, version=version,
        wall_s=runner.run_s, provenance=provenance(),
    )  # fmt: skip
    return study, outcome
