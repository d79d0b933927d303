"""`python -m workbench bench`: per-step compute time of every controller, estimator and MPC
backend, whole-run wall time, and the plant's RK4 step, all in one process so ratios are fair.

Shared machines are noisy: read ratios measured in the same run, not absolute microseconds.
Sections (`--sections`, default all): runs, plant, estimators, mpc, timing (every built-in
controller as the compare's timing pass measures it, wall and thread CPU, and the peers beside
ours as ratios: workbench.cli.bench_timing), startup (whole-process `run`), batch (batched
Monte Carlo: 1000 seeds in one batch, a 20-seed cell batched vs serial: workbench.cli.bench_batch),
store (a study's bookkeeping per run beside its simulation, a resume reusing every run and a
re-render of the same study: workbench.cli.bench_store), search (tuning TDC's and EnKF-TDE's
gains by search, and the search's own overhead: workbench.cli.bench_search), scale (a 100,000-run
study as a user runs it, its memory per run, and the same study on a local Dask cluster:
workbench.cli.bench_scale).
Targets (checked here and reported, never in timed tests):
  EnKF-TDE N = 100: median step <= 8 us, mean <= 10 us, and against the random-number floor
  (one step's draws alone, measured in the same run) timing-pass median <= 1.5x and mean <= 1.8x
  the floor; a 100-s run (10,000 steps, plant included) <= 0.25 s; fastest exact MPC backend
  (casadi-daqp) <= 12 us median, OSQP direct <= 30 us; whole-process
  `run --scenario paper-case1 --controller tdc` <= 0.6 s.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
import resource
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

from workbench.cli.bench_batch import batch_markdown, bench_batch, rng_floor
from workbench.cli.bench_estimators import bench_estimators, step_stats
from workbench.cli.bench_scale import bench_scale, scale_markdown
from workbench.cli.bench_search import bench_search, search_markdown
from workbench.cli.bench_store import bench_store, store_markdown
from workbench.cli.bench_targets import TARGET_STUDY_S, check_targets, target
from workbench.cli.checks import out_file
from workbench.sim.model import Plant, VehicleParams, rhs_4dof, rk4_step
from workbench.sim.registry import ControllerSpec, make_controller
from workbench.sim.runner import run
from workbench.sim.scenario import builtin_scenario
from workbench.study.results import atomic_write_text

SECTIONS = (
    "runs", "plant", "estimators", "mpc", "timing", "startup", "batch", "store", "search", "scale",
)  # fmt: skip

RUN_CONTROLLERS = [
    ControllerSpec("linear"),
    ControllerSpec("tdc"),
    ControllerSpec("enkf_tde", label="enkf_tde (N=100, fast)"),
    ControllerSpec("enkf_tde", {"estimator_options": {"n_ensemble": 50}}, "enkf_tde (N=50, fast)"),
    ControllerSpec(
        "enkf_tde", {"estimator_options": {"n_ensemble": 200}}, "enkf_tde (N=200, fast)"
    ),
    ControllerSpec(
        "enkf_tde", {"implementation": "drawn_statistics"}, "enkf_tde (N=100, drawn_statistics)"
    ),
    ControllerSpec("enkf_tde", {"implementation": "reference"}, "enkf_tde (N=100, reference)"),
    ControllerSpec("kf_tde"),
]


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--out", default="reports/bench.json", help="JSON result file")
    parser.add_argument("--repeats", type=int, default=3, help="runs per controller (best kept)")
    parser.add_argument("--quick", action="store_true", help="short runs (smoke test)")
    parser.add_argument(
        "--sections",
        default=",".join(SECTIONS),
        help=f"comma-separated parts to run (default all: {','.join(SECTIONS)})",
    )
    parser.add_argument(
        "--study",
        default=None,
        help="also time a whole study file, e.g. examples/studies/benchmark.toml (target: "
        f"under {TARGET_STUDY_S:g} s on this machine's cores)",
    )
    parser.add_argument(
        "--batch-seeds", type=int, default=1000, help="seeds of the batched TDC run (1000)"
    )
    parser.add_argument(
        "--enkf-seeds",
        type=int,
        default=100,
        help="seeds of the batched EnKF-TDE run, its time scaled to 1000 seeds (100)",
    )


def execute(args: argparse.Namespace) -> int:
    from workbench.errors import UserError

    if args.repeats < 1:
        raise UserError(f"--repeats={args.repeats}: allowed integers >= 1")
    sections = tuple(x.strip() for x in args.sections.split(",") if x.strip())
    for x in sections:
        if x not in SECTIONS:
            raise UserError(f"--sections={args.sections!r}: {x!r} is not one of {SECTIONS}")
    for flag, value in (("--batch-seeds", args.batch_seeds), ("--enkf-seeds", args.enkf_seeds)):
        if not 1 <= value <= 100_000:
            raise UserError(f"{flag}={value}: allowed integers 1..100000")
    out_file("--out", args.out)  # before the benchmark runs, not after
    out_file("--out", str(Path(args.out).with_suffix(".md")))
    result = benchmark(args.repeats, args.quick, sections, args.batch_seeds, args.enkf_seeds)
    if args.study:
        result["study"] = bench_study(args.study, args.quick)
        if not args.quick:
            wall = result["study"]["wall_s"]
            result["targets"].append(target("study file wall (s)", wall, TARGET_STUDY_S))
    out = Path(args.out)
    atomic_write_text(out, json.dumps(result, indent=2, default=float))
    atomic_write_text(out.with_suffix(".md"), markdown(result))
    print(markdown(result))
    print(f"written {out} and {out.with_suffix('.md')}")
    return 0


def machine() -> dict[str, Any]:
    model = platform.processor() or ""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                model = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return {
        "cpu_model": model,
        "cores": os.cpu_count(),
        "python": platform.python_version(),
        "numpy": np.__version__,
        "platform": platform.platform(),
        "date": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
    }


def bench_runs(repeats: int, duration: float) -> list[dict[str, Any]]:
    """Each controller's per-step time (runner's perf_counter_ns) and whole-run wall time."""
    scenario = builtin_scenario("paper-case1").with_(
        duration=duration, steady_start=min(20.0, duration / 2)
    )
    rows = []
    for spec in RUN_CONTROLLERS:
        best: dict[str, Any] | None = None
        for rep in range(repeats):
            trace = run(scenario, make_controller(spec), seed=rep)
            row = {
                "controller": spec.display,
                **step_stats(trace.compute_ns),
                "run_wall_s": trace.wall_s,
                # the runner's own cost per step (plant, sensors, logs): the run minus the law
                "outside_law_us": (trace.wall_s - trace.compute_ns.sum() / 1e9)
                / max(1, len(trace.compute_ns))
                * 1e6,
            }
            if best is None or row["run_wall_s"] < best["run_wall_s"]:
                best = row
        rows.append(best)
    return rows


def bench_plant(n: int) -> dict[str, float]:
    """One RK4 step of dt: the scalar fast path vs the numpy equations (reference)."""
    p = VehicleParams()
    plant = Plant(p)
    tau = [100.0, 50.0, 20.0]
    t0 = time.perf_counter_ns()
    for _ in range(n):
        plant.advance(tau, 1)
    fast = (time.perf_counter_ns() - t0) / n / 1e3
    state = np.zeros(8)
    tau4 = np.array([100.0, 50.0, 20.0, 0.0])

    def f(x):
        return rhs_4dof(p, x, tau4)

    m = max(1, n // 10)
    t0 = time.perf_counter_ns()
    for _ in range(m):
        state = rk4_step(f, state, 0.01)
    ref = (time.perf_counter_ns() - t0) / m / 1e3
    return {"rk4_step_fast_us": fast, "rk4_step_numpy_us": ref, "ratio_numpy_over_fast": ref / fast}


def bench_mpc(n: int) -> list[dict[str, Any]]:
    from workbench.cli.bench_mpc import bench_backends

    try:
        return bench_backends(n=n)
    except Exception as exc:  # noqa: BLE001
        return [{"name": "mpc", "error": f"{type(exc).__name__}: {exc}"}]


def bench_study(path: str, quick: bool) -> dict[str, Any]:
    """Wall time of a whole study (all cores, results in a temporary directory)."""
    from workbench.study.api import execute_study
    from workbench.study.settings import run_settings
    from workbench.study.studyfile import MAX_SEEDS

    with tempfile.TemporaryDirectory(prefix="bench-study-") as tmp:
        t0 = time.perf_counter()
        settings = run_settings(out=tmp, quick=quick, seeds_max=MAX_SEEDS)
        run = execute_study(path, settings)
        wall = time.perf_counter() - t0
    return {
        "file": str(path),
        "runs": len(run.outcome.tasks),
        "cells": len(run.study.experiments[0].cells),
        "seeds": len(run.study.meta["seeds"]),
        "jobs": os.cpu_count(),
        "wall_s": wall,
    }


def benchmark(
    repeats: int = 3,
    quick: bool = False,
    sections: tuple[str, ...] = SECTIONS,
    batch_seeds: int = 1000,
    enkf_seeds: int = 100,
) -> dict[str, Any]:
    from workbench.cli import bench_timing

    t0 = time.perf_counter()
    duration = 10.0 if quick else 100.0
    result: dict[str, Any] = {"machine": machine(), "quick": quick, "sections": list(sections)}
    result["run_duration_s"] = duration
    if "runs" in sections:
        result["runs"] = bench_runs(1 if quick else repeats, duration)
    if "plant" in sections:
        result["plant"] = bench_plant(2000 if quick else 20000)
    if "estimators" in sections:
        result["estimators"] = bench_estimators(500 if quick else 5000)
    if "mpc" in sections:
        result["mpc"] = bench_mpc(50 if quick else 400)
    if "timing" in sections:
        result["rng_floor"] = rng_floor()  # beside the steps it is a floor of
        result["timing"] = bench_timing.bench_timing(1 if quick else repeats, quick)
        result["peers"] = bench_timing.peer_ratios(result["timing"], result.get("estimators", []))
    if "startup" in sections:
        result["startup"] = bench_timing.startup(2 if quick else 5)
    if "batch" in sections:
        result["batch"] = bench_batch(quick, batch_seeds, enkf_seeds, repeats)
    if "store" in sections:
        result["store"] = bench_store(quick)
    if "search" in sections:
        result["search"] = bench_search(quick)
    if "scale" in sections:
        result["scale"] = bench_scale(quick)
    result["targets"] = check_targets(result)
    result["peak_rss_mb"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    result["bench_wall_s"] = time.perf_counter() - t0
    return result


def markdown(result: dict[str, Any]) -> str:
    from workbench.cli import bench_timing

    m = result["machine"]
    lines = [
        "# Benchmark",
        "",
        f"Machine: {m['cpu_model']} ({m['cores']} cores), Python {m['python']}, numpy {m['numpy']},"
        f" {m['date']}. One process; read ratios, not absolute values, on a shared machine.",
    ]
    if "runs" in result:
        lines += [
            "",
            f"## Per-step controller time, paper-case1, {result['run_duration_s']:g}-s runs",
            "",
            "| controller | median us | p95 us | max us | mean us | run wall s | runner us/step |",
            "|---|---:|---:|---:|---:|---:|---:|",
        ]
        for row in result["runs"]:
            lines.append(
                f"| {row['controller']} | {row['median_us']:.1f} | {row['p95_us']:.1f} | "
                f"{row['max_us']:.0f} | {row['mean_us']:.1f} | {row['run_wall_s']:.3f} | "
                f"{row.get('outside_law_us', math.nan):.1f} |"
            )
    if "plant" in result:
        p = result["plant"]
        lines += [
            "",
            f"Plant RK4 step (dt = 0.01 s): scalar {p['rk4_step_fast_us']:.2f} us, numpy "
            f"equations {p['rk4_step_numpy_us']:.2f} us ({p['ratio_numpy_over_fast']:.1f}x).",
        ]
    if "estimators" in result:
        lines += [
            "",
            "## Estimators on the same problem (case 1 noise, N = 100)",
            "",
            "| estimator | median us | p95 us | mean us | median / fast |",
            "|---|---:|---:|---:|---:|",
        ]
        for row in result["estimators"]:
            if "error" in row:
                lines.append(f"| {row['estimator']} | error: {row['error']} | | | |")
                continue
            lines.append(
                f"| {row['estimator']} | {row['median_us']:.1f} | {row['p95_us']:.1f} | "
                f"{row['mean_us']:.1f} | {row.get('median_ratio_to_fast', math.nan):.1f} |"
            )
    if "mpc" in result:
        lines += ["", "## MPC backends (whole step at decision steps)", ""]
        lines += ["| backend | median us | p95 us | backend's own solve us | failures |",
                  "|---|---:|---:|---:|---:|"]  # fmt: skip
        for row in result["mpc"]:
            if "error" in row:
                lines.append(f"| {row['name']} | error: {row['error']} | | | |")
                continue
            lines.append(
                f"| {row['name']} | {row['step_median_us']:.1f} | {row['step_p95_us']:.1f} | "
                f"{row['solver_time_us_mean']:.1f} | {row['solver_failures']} |"
            )
    lines += bench_timing.markdown(result)
    if "batch" in result:
        lines += batch_markdown(result["batch"])
    if "store" in result:
        lines += store_markdown(result["store"])
    if "search" in result:
        lines += search_markdown(result["search"])
    if "scale" in result:
        lines += scale_markdown(result["scale"])
    lines += ["", "## Targets", ""]
    lines += ["| target | measured | limit | met | floor here | measured / floor |"]
    lines += ["|---|---:|---:|---|---:|---:|"]
    for t in result["targets"]:
        value = "n/a" if t["measured"] is None else f"{t['measured']:.3g}"
        floor = "" if t.get("floor") is None else f"{t['floor']:.3g}"
        ratio = "" if t.get("ratio") is None else f"{t['ratio']:.2f}x"
        met = "yes" if t["met"] else "NO"
        lines.append(f"| {t['target']} | {value} | {t['limit']:g} | {met} | {floor} | {ratio} |")
    lines += ["", "Floor: the EnKF's own random draws alone, measured in this run (see above)."]
    if "rng_floor" in result:
        f = result["rng_floor"]
        lines += [
            f"In the timing section: {f['normals_per_step']} standard normals per step, "
            f"{f['step_draw_median_us']:.2f} us (median of single-step draws).",
        ]
    lines += [
        "",
        f"Peak RSS {result['peak_rss_mb']:.0f} MB; bench wall {result['bench_wall_s']:.1f} s.",
        "",
    ]
    return "\n".join(lines)
