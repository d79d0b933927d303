"""The timing pass: every compute time the report quotes, measured serially in one quiet process.

Why: the accuracy runs share the cores with each other (process pool, Dask), so the per-step
times they record measure contention as much as the controller (they grow with the workers). Their
numbers are exact, but their clocks are not. After them, with none of our workers left, this
pass replays each timed cell in the main process:

- timed cells: every cell of the experiments whose kind is in TIMED_KINDS (Tables 4 and 8, and
  so the cells of the claim "less time than MPC"), once per (scenario, controller spec);
- the cell's first `reps` seeds are re-run through the ordinary closed loop, one timed run
  each (`workbench.study.timing_seeds`: which seeds, and one entry per seed that the report
  puts an interval on and pairs with the baseline's); the simulation is deterministic: the
  controller sees exactly the observations of the recorded run, which is checked by comparing
  each replay's RMS with its recorded row's, bit for bit;
- one warm-up run over the first WARMUP_FRACTION of the duration on the first timed seed
  (discarded: imports, solver set-up, caches, all paid within the first steps), then the
  `reps` timed full runs, each with a freshly built controller like every accuracy run, the
  cyclic GC paused (the runner's);
- around each `controller.step`: thread CPU time (`thread_time_ns`) outside, wall time
  (`perf_counter_ns`) inside, so the wall figure carries only one clock call of overhead;
- summaries over the decision steps of all timed runs: median, mean, p95, p99, max (wall and
  CPU), per-run totals (Table 4) per run, and the per-seed entries.

Whether the machine looked shared is measured, not assumed (`workbench.study.machine`): over
SAMPLE_S before and after the pass, while this process sleeps, the busy fraction of all cores
(/proc/stat) is other work; the load average over one minute and the runnable-task count
(/proc/loadavg) are recorded beside it.
A misbehaving controller is a failed timing row, never a crash of the pass; a cell whose
recorded accuracy run failed is not replayed (it may have hung, or ended its worker process).
"""

from __future__ import annotations

import gc
import math
import os
import sys
import time
from dataclasses import dataclass
from typing import Any

import numpy as np

from workbench.sim.metrics import AXES, run_metrics
from workbench.sim.registry import ControllerSpec, controller_entries, make_controller
from workbench.sim.runner import run
from workbench.sim.scenario import Scenario
from workbench.study.experiment_manifest import cell_run_ids
from workbench.study.experiments import Experiment
from workbench.study.machine import (
    SAMPLE_S,
    SHARED_BUSY_CORES,
    looked_shared,
    machine_activity,
    machine_id,
)
from workbench.study.results import ResultStore
from workbench.study.timing_seeds import SEEDS_TEXT, replays_match, seed_entries, timed_seeds

TIMED_KINDS = ("run_time", "step_time")
DEFAULT_REPS = 3
WARMUP_RUNS = 1
WARMUP_FRACTION = 0.1  # of the cell's duration (at least one step)
PERCENTILES = tuple(range(0, 101))
STATS = ("median", "mean", "p95", "p99", "max")


@dataclass(frozen=True)
class TimedCell:
    """One (scenario, controller spec) whose compute time the report quotes."""

    scenario: Scenario
    spec: ControllerSpec
    seed: int
    run_id: str  # the recorded accuracy run this replays
    seeds: tuple[int, ...] = ()  # every seed of the cell and its run id (default: seed alone)
    run_ids: tuple[str, ...] = ()

    @property
    def key(self) -> str:
        return timing_key(self.scenario.digest(), self.spec.key())


def timing_key(scenario_digest: str, spec_key: str) -> str:
    """How the report finds a cell's timing row (manifest cells carry both fields)."""
    return f"{scenario_digest}|{spec_key}"


def timed_cells(experiments: list[Experiment], version: str) -> list[TimedCell]:
    """The cells of the timed experiments, once each, in plan order (unavailable ones skipped)."""
    out: dict[str, TimedCell] = {}
    for exp in experiments:
        if exp.kind not in TIMED_KINDS and not exp.timed:
            continue
        for cell in exp.cells:
            if cell.unavailable or not cell.seeds:
                continue
            ids = tuple(cell_run_ids(cell, version))
            tc = TimedCell(cell.scenario, cell.spec, cell.seeds[0], ids[0], tuple(cell.seeds), ids)
            out.setdefault(tc.key, tc)
    return list(out.values())


# --- the measurement ------------------------------------------------------------------------------


class Stopwatch:
    """Wraps a controller: times each `step` with both clocks; everything else is the inner's."""

    def __init__(self, inner: Any) -> None:
        self.inner = inner
        self.wall_ns: list[int] = []
        self.cpu_ns: list[int] = []

    def __getattr__(self, name: str) -> Any:  # name, needs_oracle, estimate, info, options, ...
        return getattr(self.inner, name)

    def reset(self, ctx: Any) -> None:
        self.inner.reset(ctx)

    def step(self, obs: Any) -> Any:
        cpu, wall = time.thread_time_ns, time.perf_counter_ns
        c0 = cpu()
        w0 = wall()
        tau = self.inner.step(obs)
        w1 = wall()
        c1 = cpu()
        self.wall_ns.append(w1 - w0)
        self.cpu_ns.append(c1 - c0)
        return tau


def clock_overhead_ns(n: int = 20000) -> dict[str, float]:
    """Median time the nested clock calls add to an empty step (not subtracted: stated)."""
    cpu, wall = time.thread_time_ns, time.perf_counter_ns
    w = np.empty(n, np.int64)
    c = np.empty(n, np.int64)
    for i in range(n):
        c0 = cpu()
        w0 = wall()
        w1 = wall()
        c1 = cpu()
        w[i], c[i] = w1 - w0, c1 - c0
    return {"wall_ns": float(np.median(w)), "cpu_ns": float(np.median(c))}


def summarise(ns: np.ndarray, prefix: str) -> dict[str, float]:
    """median, mean, p95, p99, max of per-step times in us."""
    us = np.asarray(ns, float) / 1e3
    if len(us) == 0:
        return {f"{prefix}_{s}_us": math.nan for s in STATS}
    return {
        f"{prefix}_median_us": float(np.median(us)),
        f"{prefix}_mean_us": float(us.mean()),
        f"{prefix}_p95_us": float(np.percentile(us, 95)),
        f"{prefix}_p99_us": float(np.percentile(us, 99)),
        f"{prefix}_max_us": float(us.max()),
    }


def warmup_scenario(sc: Scenario) -> Scenario:
    """The first WARMUP_FRACTION of the cell's run (the same seed, so the same first steps)."""
    duration = max(1, round(sc.duration * WARMUP_FRACTION / sc.T)) * sc.T
    if duration >= sc.duration:
        return sc
    return sc.with_(duration=duration, steady_start=min(sc.steady_start, duration / 2))


def _one_run(
    cell: TimedCell, entries: dict[str, Any], budget_s: float | None, warmup: bool, seed: int
):
    """(trace, stopwatch) of one closed-loop run; raises only for a constructor failure."""
    watch = Stopwatch(make_controller(cell.spec, entries))
    scenario = warmup_scenario(cell.scenario) if warmup else cell.scenario
    gc.collect()  # start each run with no garbage pending
    trace = run(scenario, watch, seed=seed, step_budget_s=budget_s)
    return trace, watch


def time_cell(
    cell: TimedCell,
    entries: dict[str, Any],
    reps: int,
    budget_s: float | None = None,
    recorded: dict[str, dict[str, Any]] | None = None,
) -> dict[str, Any]:
    """Warm-up + `reps` timed runs of one cell, one per seed -> one timing row (never raises).
    `recorded`: the accuracy runs' rows by run id."""
    timed = timed_seeds(cell.seeds or (cell.seed,), cell.run_ids or (cell.run_id,), reps, recorded)
    seed, run_id = timed[0] if timed else (cell.seed, cell.run_id)
    first = (recorded or {}).get(run_id)
    row: dict[str, Any] = {
        "key": cell.key,
        "scenario": cell.scenario.name,
        "scenario_digest": cell.scenario.digest(),
        "spec_key": cell.spec.key(),
        "label": cell.spec.display,
        "seed": seed,
        "run_id": run_id,
        "seeds": [s for s, _ in timed],
        "reps": reps,
        "warmup_runs": WARMUP_RUNS,
        "status": "ok",
        "reason": "",
    }
    if first is not None and first.get("status") == "failed":
        # nothing to time, and replaying a run that hung or ended its worker process would
        # hang or end this one (the compare's own process)
        row["status"] = "failed"
        row["reason"] = f"not timed: its run failed ({first.get('reason') or 'no reason'})"
        return row
    runs = []
    try:
        for i in range(WARMUP_RUNS + reps):
            warm = i < WARMUP_RUNS
            s = seed if warm else timed[i - WARMUP_RUNS][0]
            trace, watch = _one_run(cell, entries, budget_s, warm, s)
            if trace.status != "ok":
                row["status"], row["reason"] = trace.status, trace.reason or trace.status
                return row
            if i >= WARMUP_RUNS:
                runs.append((trace, watch))
    except Exception as exc:  # noqa: BLE001 - a broken controller is a failed row, not a crash
        row["status"], row["reason"] = "failed", f"{type(exc).__name__}: {exc}"
        return row
    row.update(_summary(runs))
    row["per_seed"] = seed_entries(runs, row["seeds"], row["decision_period"], row["duration_s"])
    records = recorded or {}
    checks = [_same_run(t, records.get(r)) for (t, _), (_, r) in zip(runs, timed, strict=True)]
    row["replay_same_run"] = replays_match(checks)
    return row


def _summary(runs: list) -> dict[str, Any]:
    period = max(1, runs[0][0].decision_period)
    wall = np.concatenate([np.asarray(w.wall_ns, np.int64)[::period] for _, w in runs])
    cpu = np.concatenate([np.asarray(w.cpu_ns, np.int64)[::period] for _, w in runs])
    after_first = np.concatenate([np.asarray(w.wall_ns, np.int64)[period::period] for _, w in runs])
    totals = [sum(w.wall_ns) / 1e9 for _, w in runs]
    cpu_totals = [sum(w.cpu_ns) / 1e9 for _, w in runs]
    rep_means = [float(np.mean(np.asarray(w.wall_ns)[::period])) / 1e3 for _, w in runs]
    out: dict[str, Any] = {
        "decision_period": period,
        "steps": len(runs[0][1].wall_ns),
        "decision_steps": len(wall) // len(runs),
        "duration_s": float(runs[0][0].t[-1]),
        **summarise(wall, "wall"),
        **summarise(cpu, "cpu"),
        "wall_max_after_first_us": float(after_first.max()) / 1e3 if len(after_first) else math.nan,
        "rep_wall_mean_us": rep_means,
        "run_compute_s": float(np.median(totals)),
        "run_compute_min_s": float(min(totals)),
        "run_compute_max_s": float(max(totals)),
        "run_cpu_s": float(np.median(cpu_totals)),
        "run_wall_s": float(np.median([t.wall_s for t, _ in runs])),
        "cpu_over_wall": float(sum(cpu_totals) / sum(totals)) if sum(totals) else math.nan,
        "wall_percentiles_us": [round(float(v), 3) for v in np.percentile(wall / 1e3, PERCENTILES)],
    }
    out.update(per_second(runs, period, out["duration_s"]))
    solver = [t.info.get("solver_time_ns_mean") for t, _ in runs]
    solver = [s for s in solver if s is not None and math.isfinite(s)]
    out["solver_time_us"] = float(np.median(solver)) / 1e3 if solver else math.nan
    return out


def per_second(runs: list, period: int, duration: float) -> dict[str, Any]:
    """Compute per simulated second, holds included (every step's wall time summed, over the
    run's duration, as `run_compute_s / duration_s`), per repetition, with the hold steps'
    share: a controller that decides every Ts pays its decision steps and the holds between."""
    per_rep, hold_means, hold_totals = [], [], []
    for _, watch in runs:
        ns = np.asarray(watch.wall_ns, np.int64)
        holds = np.delete(ns, np.arange(0, len(ns), period))
        per_rep.append(float(ns.sum()) / 1e6 / duration)  # ms of compute per simulated s
        hold_totals.append(float(holds.sum()) / 1e6 / duration)
        hold_means.append(float(holds.mean()) / 1e3 if len(holds) else math.nan)
    return {
        "per_sim_s_ms": float(np.median(per_rep)),
        "rep_per_sim_s_ms": per_rep,
        "hold_per_sim_s_ms": float(np.median(hold_totals)),
        "hold_mean_us": float(np.median(hold_means)),
    }


def _same_run(trace: Any, recorded: dict[str, Any] | None) -> bool | None:
    """Does the replay reproduce the recorded accuracy run (its RMS, bit for bit)?"""
    if recorded is None or recorded.get("status") != "ok":
        return None
    ours = run_metrics(trace)
    cols = [f"rms_{kind}_{a}" for kind in ("whole", "steady") for a in AXES]
    return all(_equal(ours[c], recorded.get(c)) for c in cols)


def _equal(a: Any, b: Any) -> bool:
    if b is None:  # NaN is stored as None
        return isinstance(a, float) and math.isnan(a)
    return float(a) == float(b)


# --- the pass -------------------------------------------------------------------------------------


def timing_pass(
    cells: list[TimedCell],
    sources: tuple[str, ...] = (),
    reps: int = DEFAULT_REPS,
    budget_s: float | None = None,
    recorded: dict[str, dict[str, Any]] | None = None,
    version: str = "",
) -> dict[str, Any]:
    """Time every cell serially in this process -> the timing document (meta + rows)."""
    start = time.perf_counter()
    entries = controller_entries(list(sources))
    recorded = recorded or {}
    quiet: dict[str, Any] = {}  # nothing to time: no sampling either
    before = machine_activity() if cells else quiet
    overhead = clock_overhead_ns() if cells else {}
    rows = [time_cell(c, entries, reps, budget_s, recorded) for c in cells]
    after = machine_activity() if cells else quiet
    shared = [looked_shared(a) for a in (before, after)]
    return {
        "meta": {
            "code_version": version,
            "machine": machine_id(),
            "process": f"the main process (pid {os.getpid()}), serially, after the "
            "accuracy runs (no worker of ours running)",
            "pid": os.getpid(),
            "python_executable": sys.executable,
            "reps": reps,
            "warmup_runs": WARMUP_RUNS,
            "warmup_fraction": WARMUP_FRACTION,
            "seed": SEEDS_TEXT,
            "gc": "paused during each run (the runner's), collected before each",
            "clocks": "wall: time.perf_counter_ns inside; CPU: time.thread_time_ns outside",
            "clock_overhead_ns": overhead,
            "activity_before": before,
            "activity_after": after,
            "shared_rule": f"other work >= {SHARED_BUSY_CORES} cores while we slept "
            f"{SAMPLE_S} s (/proc/stat)",
            "machine_looked_shared": None if None in shared else any(shared),
            "cells": len(cells),
            "wall_s": time.perf_counter() - start,
        },
        "rows": rows,
    }


def reusable(doc: dict[str, Any] | None, cells: list[TimedCell], version: str, reps: int) -> bool:
    """A timing file from an earlier compare is reused (--resume) only for the same code, the
    same machine, the same repetitions and every cell this compare times."""
    if not doc or "meta" not in doc:
        return False
    meta = doc["meta"]
    keys = {r.get("key") for r in doc.get("rows", [])}
    return (
        meta.get("code_version") == version
        and meta.get("machine") == machine_id()
        and meta.get("reps") == reps
        and all(c.key in keys for c in cells)
    )


def run_timing(
    store: ResultStore,
    experiments: list[Experiment],
    rows: dict[str, dict[str, Any]],
    version: str,
    sources: tuple[str, ...],
    budget_s: float | None,
    reps: int,
    resume: bool,
) -> dict[str, Any]:
    """The compare's hook: reuse (--resume) or run the pass, write data/timing.json."""
    cells = timed_cells(experiments, version)
    old = store.read_timing() if resume else None
    if reusable(old, cells, version, reps):
        old["meta"]["reused"] = True
        store.write_timing(old)
        return old
    doc = timing_pass(cells, sources, reps, budget_s, rows, version)
    doc["meta"]["reused"] = False
    store.write_timing(doc)
    return doc
