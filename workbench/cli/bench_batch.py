"""The batched Monte Carlo benchmark (part of `python -m workbench bench`).

Targets (measured here, never in timed tests):
  - 1000 seeds of a 100-s TDC run on paper-case1 in one batch: <= 3 s;
  - the same for EnKF-TDE (N = 100): <= 60 s; it draws 6 x 10^9 normals, so a routine bench
    runs fewer seeds (`--enkf-seeds`) and scales the time to 1000 seeds, saying so;
  - the same EnKF-TDE seeds split evenly across one worker process per core
    (workbench.cli.bench_split): <= SPLIT_OVER_FLOOR x the draws' floor / the cores;
  - a 20-seed cell of TDC and of KF-TDE: batched >= 8x faster than 20 serial runs, both measured
    in this run (median of `repeats`).
Wall time (perf_counter) is the target's measure; the process CPU time beside it shows how much
of the wall time a busy machine took away.
"""

from __future__ import annotations

import statistics
import time
from collections.abc import Callable
from typing import Any

import numpy as np

from workbench.cli.bench_split import split_many
from workbench.sim.batch import run_batch
from workbench.sim.registry import ControllerSpec, make_controller
from workbench.sim.runner import run
from workbench.sim.scenario import builtin_scenario

TARGETS = {"tdc_1000_s": 3.0, "enkf_1000_s": 60.0, "cell20_speedup": 8.0}
SPLIT_OVER_FLOOR = 1.4  # the split EnKF-TDE batch against the floor shared by the cores
SEEDS = 1000


def _timed(fn: Callable[[], Any]) -> tuple[float, float]:
    """(wall s, CPU s of this process) of one call."""
    w, c = time.perf_counter(), time.process_time()
    fn()
    return time.perf_counter() - w, time.process_time() - c


def _factory(spec: ControllerSpec) -> Callable[[], Any]:
    return lambda: make_controller(spec)


def _many(spec: ControllerSpec, scenario, seeds: int) -> dict[str, Any]:
    wall, cpu = _timed(lambda: run_batch(scenario, _factory(spec), range(seeds)))
    scale = SEEDS / seeds
    return {
        "controller": spec.display,
        "seeds": seeds,
        "wall_s": wall,
        "cpu_s": cpu,
        f"wall_s_{SEEDS}_seeds": wall * scale,
        "extrapolated": seeds != SEEDS,
        "ms_per_seed": wall / seeds * 1e3,
    }


def _cell(spec: ControllerSpec, scenario, seeds: int, repeats: int) -> dict[str, Any]:
    """A cell batched vs the same seeds run one by one (medians of `repeats`)."""
    make = _factory(spec)
    batched, serial = [], []
    for _ in range(repeats):
        batched.append(_timed(lambda: run_batch(scenario, make, range(seeds))))
        serial.append(_timed(lambda: [run(scenario, make(), s) for s in range(seeds)]))
    bw = statistics.median(w for w, _ in batched)
    sw = statistics.median(w for w, _ in serial)
    bc = statistics.median(c for _, c in batched)
    sc = statistics.median(c for _, c in serial)
    return {
        "controller": spec.display,
        "seeds": seeds,
        "batched_wall_s": bw,
        "serial_wall_s": sw,
        "speedup_wall": sw / bw,
        "batched_cpu_s": bc,
        "serial_cpu_s": sc,
        "speedup_cpu": sc / bc,
    }


def rng_floor(n_ensemble: int = 100, calls: int = 2000) -> dict[str, Any]:
    """What the EnKF's random numbers alone cost on this machine: a floor under any target.

    Every step the filter draws 2 x N x 3 standard normals from its own stream (the streams are
    fixed: the same seed must give the same numbers), so no implementation of those draws
    steps faster than one such draw, nor runs 1000 seeds faster than 1000 x steps of them.
    Median of `calls` draws into a reused buffer, as the filter draws them.
    """
    rng = np.random.default_rng(0)
    per_step = np.empty((2, n_ensemble, 3))
    times = []
    for _ in range(calls):
        t0 = time.perf_counter_ns()
        rng.standard_normal(out=per_step)
        times.append(time.perf_counter_ns() - t0)
    bulk = np.empty((64, 2, n_ensemble, 3))
    t0 = time.perf_counter_ns()
    for _ in range(20):
        rng.standard_normal(out=bulk)
    ns_per_normal = (time.perf_counter_ns() - t0) / (20 * bulk.size)
    normals_1000 = SEEDS * 10_000 * per_step.size  # 1000 seeds x 100 s at T = 0.01 s
    return {
        "normals_per_step": per_step.size,
        "step_draw_median_us": statistics.median(times) / 1e3,
        "ns_per_normal_bulk": ns_per_normal,
        f"draws_{SEEDS}_seeds_100s_s": normals_1000 * ns_per_normal * 1e-9,
    }


def bench_batch(
    quick: bool = False, seeds: int = SEEDS, enkf_seeds: int = 100, repeats: int = 3
) -> dict[str, Any]:
    """The batched figures; `quick` shortens the runs to 10 s and the seed counts to a tenth."""
    scenario = builtin_scenario("paper-case1")
    if quick:
        scenario = scenario.with_(duration=10.0, steady_start=5.0)
        seeds, enkf_seeds, repeats = max(1, seeds // 10), max(1, enkf_seeds // 10), 1
    return {
        "duration_s": scenario.duration,
        "rng_floor": rng_floor(),
        "many": [
            _many(ControllerSpec("tdc"), scenario, seeds),
            _many(ControllerSpec("enkf_tde", label="enkf_tde (N=100)"), scenario, enkf_seeds),
        ],
        "split": split_many(
            ControllerSpec("enkf_tde", label="enkf_tde (N=100)"), scenario, enkf_seeds
        ),  # fmt: skip
        "cell": [
            _cell(ControllerSpec("tdc"), scenario, 20, repeats),
            _cell(ControllerSpec("kf_tde"), scenario, 20, repeats),
        ],
    }


def batch_targets(batch: dict[str, Any]) -> list[tuple[str, float, float, bool, float | None]]:
    """(name, measured, limit, at most?, floor or None) of each target, for 100-s runs only."""
    if batch["duration_s"] != 100.0:
        return []
    tdc, enkf = batch["many"]
    enkf_floor = batch["rng_floor"][f"draws_{SEEDS}_seeds_100s_s"]
    out = []
    for row, key, floor in ((tdc, "tdc_1000_s", None), (enkf, "enkf_1000_s", enkf_floor)):
        how = f"scaled from {row['seeds']} seeds" if row["extrapolated"] else "measured"
        name = f"{row['controller']}: {SEEDS} seeds x 100 s batched, wall s ({how})"
        out.append((name, row[f"wall_s_{SEEDS}_seeds"], TARGETS[key], True, floor))
    split = batch.get("split")
    if split:
        how = f"scaled from {split['seeds']} seeds" if split["extrapolated"] else "measured"
        name = (f"{split['controller']}: {SEEDS} seeds x 100 s split across {split['jobs']} "
                f"processes, wall s ({how})")  # fmt: skip
        shared = enkf_floor / split["jobs"]
        out.append((name, split[f"wall_s_{SEEDS}_seeds"], SPLIT_OVER_FLOOR * shared, True, shared))
    for row in batch["cell"]:
        name = f"{row['controller']}: 20-seed cell, serial / batched wall"
        out.append((name, row["speedup_wall"], TARGETS["cell20_speedup"], False, None))
    return out


def batch_markdown(batch: dict[str, Any]) -> list[str]:
    floor = batch["rng_floor"]
    lines = [
        "",
        f"## Batched Monte Carlo (paper-case1, {batch['duration_s']:g}-s runs)",
        "",
        f"The EnKF's own draws, {floor['normals_per_step']} standard normals per step: "
        f"{floor['step_draw_median_us']:.2f} us per step (median), "
        f"{floor['ns_per_normal_bulk']:.1f} ns per normal in bulk, so "
        f"{floor[f'draws_{SEEDS}_seeds_100s_s']:.0f} s for {SEEDS} seeds x 100 s before any "
        "filtering: a floor under the EnKF targets on this machine.",
        "",
        "| controller | seeds | wall s | CPU s | ms per seed | wall s for 1000 seeds |",
        "|---|---:|---:|---:|---:|---:|",
    ]
    for row in batch["many"]:
        scaled = f"{row[f'wall_s_{SEEDS}_seeds']:.2f}" + (
            " (scaled)" if row["extrapolated"] else ""
        )
        lines.append(
            f"| {row['controller']} | {row['seeds']} | {row['wall_s']:.2f} | {row['cpu_s']:.2f} | "
            f"{row['ms_per_seed']:.2f} | {scaled} |"
        )
    split = batch.get("split")
    if split:
        scaled = split[f"wall_s_{SEEDS}_seeds"]
        shared = floor[f"draws_{SEEDS}_seeds_100s_s"] / split["jobs"]
        lines += [
            "",
            f"Split across {split['jobs']} worker processes ({split['units']} even parts, pool "
            f"warmed first): {split['controller']}, {split['seeds']} seeds in "
            f"{split['wall_s']:.2f} s wall, {scaled:.2f} s for {SEEDS} seeds"
            + (" (scaled)" if split["extrapolated"] else "")
            + f"; the floor shared by the cores {shared:.0f} s.",
        ]
    lines += [
        "",
        "| 20-seed cell | serial wall s | batched wall s | speed-up (wall) | speed-up (CPU) |",
        "|---|---:|---:|---:|---:|",
    ]
    for row in batch["cell"]:
        lines.append(
            f"| {row['controller']} | {row['serial_wall_s']:.2f} | {row['batched_wall_s']:.2f} | "
            f"{row['speedup_wall']:.1f}x | {row['speedup_cpu']:.1f}x |"
        )
    lines += [
        "",
        "A batched run has no per-step controller time: the step times above are per-seed runs.",
    ]
    return lines
