"""A big study, measured (`bench --sections scale`): RUNS = CELLS x SEEDS batched 5-s TDC runs
on paper-case1 (a drag sweep, as the bookkeeping section's study, workbench.cli.bench_store),
run as a user runs it: `python -m workbench study FILE --no-timing --yes --out DIR` on every
core, in a fresh process.

- wall: the whole command (start-up, the runs, the results database, the report); target
  TARGET_S;
- memory per run: the study process's own peak RSS (its workers' batches are theirs) at RUNS
  and at SMALL_CELLS x SEEDS runs; the difference over the runs added is what one more run
  costs the process that holds the rows;
- Dask: the same study on a local Dask cluster (a scheduler and two worker processes of one
  thread on this machine), its rows compared with the local run's, every accuracy column
  bit for bit (wall-clock columns aside).
(--quick: a smaller study of 1-s runs.)
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

from workbench.cli.bench_store import study_text

CELLS, SMALL_CELLS, SEEDS, DURATION_S = 1000, 200, 100, 5.0
QUICK = (40, 10, 20, 1.0)
TARGET_S = 60.0  # the whole command, RUNS runs
WALL_CLOCK = ("wall_s", "step_us", "compute", "solver_time")

# the CLI in a process that says its own peak RSS when done (a file, so stdout stays the CLI's)
DRIVER = """
import json, resource, sys
from workbench.cli.main import main
code = main(sys.argv[2:])
rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
open(sys.argv[1], "w").write(json.dumps({"code": code, "peak_rss_mb": rss}))
"""


def _study(argv: list[str], report: Path) -> dict[str, Any]:
    """Wall s of one CLI command in a fresh process, and that process's own peak RSS."""
    import workbench

    root = str(Path(workbench.__file__).resolve().parents[1])  # this tree, not another install
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([root, os.environ.get("PYTHONPATH", "")])}
    t0 = time.perf_counter()
    proc = subprocess.run([sys.executable, "-c", DRIVER, str(report), *argv], env=env,
                          capture_output=True, text=True)  # fmt: skip
    wall = time.perf_counter() - t0
    if proc.returncode != 0 or not report.is_file():
        raise RuntimeError(f"{' '.join(argv)}: {proc.stderr.strip()[-300:]}")
    done = json.loads(report.read_text())
    if done["code"] != 0:
        raise RuntimeError(f"{' '.join(argv)}: exit {done['code']}: {proc.stderr.strip()[-300:]}")
    return {"wall_s": wall, "peak_rss_mb": done["peak_rss_mb"]}


def _rows(out: Path) -> Any:
    from workbench.study.store import ResultStore

    frame = ResultStore(out).read_runs_table()
    keep = [c for c in frame.columns if not any(t in c for t in WALL_CLOCK)]
    return frame[sorted(keep)].sort_values("run_id").reset_index(drop=True)


def _dask(path: Path, out: Path, tmp: Path) -> dict[str, Any]:
    try:
        from distributed import LocalCluster
    except ImportError as exc:  # pragma: no cover - a declared dependency
        return {"error": str(exc)}
    with LocalCluster(
        n_workers=2, threads_per_worker=1, processes=True, dashboard_address=":0"
    ) as cluster:
        argv = ["study", str(path), "--no-timing", "--yes", "--out", str(out),
                "--executor", "dask", "--scheduler", cluster.scheduler_address]  # fmt: skip
        return _study(argv, tmp / "dask.json")


def bench_scale(quick: bool = False) -> dict[str, Any]:
    cells, small, seeds, duration = QUICK if quick else (CELLS, SMALL_CELLS, SEEDS, DURATION_S)
    result: dict[str, Any] = {"cells": cells, "seeds": seeds, "runs": cells * seeds,
                              "run_duration_s": duration, "jobs": os.cpu_count()}  # fmt: skip
    with tempfile.TemporaryDirectory(prefix="bench-scale-") as tmp_text:
        tmp = Path(tmp_text)
        runs: dict[int, dict[str, Any]] = {}
        for n in (small, cells):
            path, out = tmp / f"scale{n}.toml", tmp / f"out{n}"
            path.write_text(study_text(n, seeds, duration))
            argv = ["study", str(path), "--no-timing", "--yes", "--out", str(out)]
            runs[n] = _study(argv, tmp / f"local{n}.json")
        big, little = runs[cells], runs[small]
        added = (cells - small) * seeds
        result.update(
            wall_s=big["wall_s"],
            peak_rss_mb=big["peak_rss_mb"],
            small_runs=small * seeds,
            small_wall_s=little["wall_s"],
            small_peak_rss_mb=little["peak_rss_mb"],
            rss_kb_per_run=(big["peak_rss_mb"] - little["peak_rss_mb"]) * 1024 / added,
        )
        dask = _dask(tmp / f"scale{cells}.toml", tmp / "dask", tmp)
        if "error" not in dask:
            a, b = _rows(tmp / f"out{cells}"), _rows(tmp / "dask")
            dask["rows_compared"] = len(a)  # the study's runs and its hidden zero-force reference
            dask["study_rows"] = int((a["controller"] != "zero_force").sum())
            dask["identical"] = bool(a.shape == b.shape and a.equals(b))
        result["dask"] = dask
    return result


def scale_targets(scale: dict[str, Any]) -> list[tuple[str, float | None, float]]:
    """(target, measured, limit); the Dask row is 1 when its rows equal the local ones."""
    runs = f"{scale['runs']} {scale['run_duration_s']:g}-s TDC runs"
    out = [(f"study of {runs}, whole command (s)", scale["wall_s"], TARGET_S)]
    dask = scale.get("dask", {})
    if "identical" in dask:
        name = f"Dask rows differing from local, {dask['rows_compared']} runs (0 = identical)"
        out.append((name, 0.0 if dask["identical"] else 1.0, 0.0))
    return out


def scale_markdown(scale: dict[str, Any]) -> list[str]:
    s, dask = scale, scale.get("dask", {})
    if "error" in dask:
        dask_text = f"Dask: {dask['error']}"
    else:
        same = "identical rows" if dask.get("identical") else "rows DIFFER"
        dask_text = (
            f"The same study on a local Dask cluster (scheduler + 2 worker processes): "
            f"{dask['wall_s']:.1f} s, {same} ({dask['rows_compared']} runs: the study's "
            f"{dask['study_rows']} and its zero-force reference's; every column but the "
            "wall-clock ones)."
        )
    return [
        "",
        f"## A big study ({s['cells']} cells x {s['seeds']} seeds = {s['runs']} batched "
        f"{s['run_duration_s']:g}-s TDC runs, {s['jobs']} cores, whole command)",
        "",
        "| runs | wall s | study process peak RSS MB |",
        "|---:|---:|---:|",
        f"| {s['small_runs']} | {s['small_wall_s']:.1f} | {s['small_peak_rss_mb']:.0f} |",
        f"| {s['runs']} | {s['wall_s']:.1f} | {s['peak_rss_mb']:.0f} |",
        "",
        f"Memory per run (the peak's growth over the runs added): {s['rss_kb_per_run']:.2f} KB.",
        dask_text,
    ]
