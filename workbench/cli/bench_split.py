"""A large batch split across processes, measured (part of `bench --sections batch`).

The seeds of one cell run as even parts, one per core, on worker processes, the units a study
makes (`workbench.study.batch_tasks.group_tasks`, `run_unit`): each seed keeps its own streams,
so the rows are those of one batch in one process (tests/test_split_batch.py). The pool is
started and warmed (imports, compiled kernels) before the clock starts: a study pays that once,
and a figure scaled from 100 seeds to 1000 must not pay it ten times.
"""

from __future__ import annotations

import multiprocessing
import os
import time
from concurrent.futures import ProcessPoolExecutor
from typing import Any

WARM_S = 0.5  # each warm-up call waits this long, so every worker takes one


def _warm(_: int) -> None:
    from workbench.sim.batch import run_batch
    from workbench.sim.registry import ControllerSpec, make_controller
    from workbench.sim.scenario import builtin_scenario

    scenario = builtin_scenario("paper-case1").with_(duration=0.1, steady_start=0.05)
    for name in ("tdc", "enkf_tde"):
        run_batch(scenario, lambda n=name: make_controller(ControllerSpec(n)), [0, 1])
    time.sleep(WARM_S)


def split_many(spec: Any, scenario: Any, seeds: int, jobs: int | None = None) -> dict[str, Any]:
    """Wall time of `seeds` seeds of one cell split evenly across `jobs` worker processes."""
    from workbench.study.batch_tasks import batch_seeds, group_tasks, run_unit
    from workbench.study.results import run_id
    from workbench.study.tasks import RunTask

    jobs = jobs or os.cpu_count() or 1
    digest, key = scenario.digest(), spec.key()
    tasks = [
        RunTask(run_id(digest, key, s, "bench"), scenario, spec, s, False, ()) for s in range(seeds)
    ]
    per_part = min(batch_seeds(scenario.n_steps), -(-seeds // jobs))
    units = group_tasks(tasks, max_batch=per_part)
    ctx = multiprocessing.get_context("spawn")
    with ProcessPoolExecutor(jobs, mp_context=ctx) as pool:
        list(pool.map(_warm, range(jobs)))
        w0, c0 = time.perf_counter(), time.process_time()
        done = [r for rows in pool.map(run_unit, units) for r in rows]
        wall, cpu = time.perf_counter() - w0, time.process_time() - c0
    ok = sum(1 for r in done if r["row"].get("status") == "ok")
    return {
        "controller": spec.display,
        "seeds": seeds,
        "jobs": jobs,
        "units": len(units),
        "ok_runs": ok,
        "wall_s": wall,
        "main_cpu_s": cpu,  # the parent only waits: its CPU is the bookkeeping of the split
        "wall_s_1000_seeds": wall * 1000 / seeds,
        "extrapolated": seeds != 1000,
    }
