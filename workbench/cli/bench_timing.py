"""The benchmark's timing-pass section, peer ratios and start-up time (see workbench.cli.bench).

Every built-in controller is timed exactly as the compare's timing pass times a cell
(workbench.study.timing: closed loop, warm-up, one timed run per seed, GC paused, wall and
thread CPU per decision step), and the peers the benchmark already times are set beside ours as
ratios, all measured in this one process and run, so the ratios are fair even when absolute
times are not.
"""

from __future__ import annotations

import math
import resource
import statistics
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

from workbench.sim.registry import ControllerSpec, controller_entries
from workbench.sim.scenario import builtin_scenario
from workbench.study.timing import TimedCell, time_cell

ROOT = Path(__file__).resolve().parents[2]
# (label, controller spec, scenario): every built-in, and the peers of ours in the same loop
TIMED = [
    ("linear", ControllerSpec("linear"), "paper-case1"),
    ("tdc", ControllerSpec("tdc"), "paper-case1"),
    ("kf_tde", ControllerSpec("kf_tde"), "paper-case1"),
    ("enkf_tde (N=100, fast)", ControllerSpec("enkf_tde"), "paper-case1"),
    (
        "enkf_tde (N=100, reference)",
        ControllerSpec("enkf_tde", {"implementation": "reference"}),
        "paper-case1",
    ),
    ("mpc (casadi)", ControllerSpec("mpc", {"backend": "casadi"}), "paper-case1-mpc"),
    ("mpc (osqp)", ControllerSpec("mpc", {"backend": "osqp"}), "paper-case1-mpc"),
    ("mpc (cvxpy)", ControllerSpec("mpc", {"backend": "cvxpy"}), "paper-case1-mpc"),
]
# (ours, peer, what the peer is): ratios peer / ours from the timing section
PEERS = [
    ("enkf_tde (N=100, fast)", "enkf_tde (N=100, reference)", "full-ensemble reference EnKF"),
    ("mpc (casadi)", "mpc (cvxpy)", "cvxpy MPC (same QP)"),
    ("mpc (osqp)", "mpc (cvxpy)", "cvxpy MPC (same QP)"),
]
KEEP = ("wall_median_us", "wall_mean_us", "wall_p95_us", "wall_p99_us", "wall_max_us")
KEEP += ("wall_max_after_first_us", "cpu_median_us", "cpu_mean_us", "cpu_p95_us", "cpu_p99_us")
KEEP += ("cpu_max_us", "run_compute_s", "run_cpu_s", "run_wall_s", "decision_steps")


def bench_timing(reps: int, quick: bool) -> list[dict[str, Any]]:
    """Timing-pass rows of every built-in controller (plus the reference EnKF and peer MPCs)."""
    entries = controller_entries()
    rows = []
    for label, spec, name in TIMED:
        sc = builtin_scenario(name)
        if quick:
            sc = sc.with_(duration=sc.duration / 10, steady_start=sc.duration / 20)
        seeds = tuple(range(reps))  # one timed run per seed, as the compare's pass
        row = time_cell(TimedCell(sc, spec, 0, "", seeds, ("",) * reps), entries, reps)
        out: dict[str, Any] = {"controller": label, "scenario": sc.name, "reps": reps}
        out["status"] = row["status"]
        if row["status"] != "ok":
            out["error"] = row["reason"]
        out.update({k: row[k] for k in KEEP if k in row})
        rows.append(out)
    return rows


def peer_ratios(timing: list[dict[str, Any]], estimators: list[dict[str, Any]]) -> list[dict]:
    """Peer / ours per statistic, from rows measured in this same run."""
    by = {r["controller"]: r for r in timing if r.get("status") == "ok"}
    out = []
    for ours, peer, what in PEERS:
        if ours in by and peer in by:
            out.append(_ratio(ours, f"{peer}: {what}", by[ours], by[peer], "wall_", "cpu_"))
    est = {r["estimator"]: r for r in estimators if "median_us" in r}
    fast = est.get("EnKF N=100 (fast)")
    for name, row in est.items():
        if fast is not None and ("filterpy" in name or "reference" in name):
            out.append(_ratio("EnKF N=100 (fast) update", name, fast, row, "", None))
    return out


def _ratio(ours: str, peer: str, a: dict, b: dict, prefix: str, cpu: str | None) -> dict:
    def r(key: str) -> float:
        x, y = a.get(key), b.get(key)
        return y / x if x and y is not None and math.isfinite(x) and math.isfinite(y) else math.nan

    row = {
        "ours": ours,
        "peer": peer,
        "ours_median_us": a.get(f"{prefix}median_us"),
        "peer_median_us": b.get(f"{prefix}median_us"),
        "median_ratio": r(f"{prefix}median_us"),
        "mean_ratio": r(f"{prefix}mean_us"),
    }
    row["cpu_median_ratio"] = r(f"{cpu}median_us") if cpu else math.nan
    return row


def startup(n: int = 5) -> dict[str, Any]:
    """Whole-process wall time of `python -m workbench run` (TDC, paper-case1) and of importing
    the command line, median of n fresh interpreters; and their CPU time (user + system), which
    a busy machine inflates far less than the wall time."""
    out: dict[str, Any] = {"runs": n}
    commands = {
        "run_tdc_paper_case1": [
            sys.executable, "-m", "workbench", "run", "--scenario", "paper-case1",
            "--controller", "tdc",
        ],
        "import_cli": [sys.executable, "-c", "import workbench.cli"],
    }  # fmt: skip
    for key, cmd in commands.items():
        walls, cpus = [], []
        for _ in range(n):
            r0, t0 = resource.getrusage(resource.RUSAGE_CHILDREN), time.perf_counter()
            done = subprocess.run(cmd, cwd=ROOT, capture_output=True, timeout=120)
            walls.append(time.perf_counter() - t0)
            r1 = resource.getrusage(resource.RUSAGE_CHILDREN)
            cpus.append(r1.ru_utime - r0.ru_utime + r1.ru_stime - r0.ru_stime)
            if done.returncode != 0:
                walls = cpus = [math.nan]
                break
        out[f"{key}_s"] = statistics.median(walls)
        out[f"{key}_cpu_s"] = statistics.median(cpus)
    return out


def markdown(result: dict[str, Any]) -> list[str]:
    """The sections above as markdown lines (empty when not run)."""
    lines: list[str] = []
    timing = result.get("timing") or []
    if timing:
        lines += [
            "",
            "## Timing-pass figures (as the compare's timing pass measures a cell)",
            "",
            "Closed loop, a warm-up over the first 10% of the run, then the repetitions; GC "
            "paused; per decision step.",
            "",
            "| controller | reps | wall median us | mean | p95 | p99 | max | max after first | "
            "CPU median us | CPU mean | run controller s |",
            "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|",
        ]
        for r in timing:
            if r.get("status") != "ok":
                lines.append(f"| {r['controller']} | {r['reps']} | {r.get('error', '')} |")
                continue
            cells = [r[k] for k in KEEP[:6]] + [r["cpu_median_us"], r["cpu_mean_us"]]
            lines.append(
                f"| {r['controller']} | {r['reps']} | "
                + " | ".join(f"{v:.1f}" for v in cells)
                + f" | {r['run_compute_s']:.3f} |"
            )
    peers = result.get("peers") or []
    if peers:
        lines += ["", "## Peers, measured in this run (peer / ours)", ""]
        lines += ["| ours | peer | ours median us | peer median us | median x | mean x | CPU x |"]
        lines += ["|---|---|---:|---:|---:|---:|---:|"]
        for p in peers:
            lines.append(
                f"| {p['ours']} | {p['peer']} | {p['ours_median_us']:.1f} | "
                f"{p['peer_median_us']:.1f} | {p['median_ratio']:.1f} | {p['mean_ratio']:.1f} | "
                f"{p['cpu_median_ratio']:.1f} |"
            )
    s = result.get("startup")
    if s:
        lines += [
            "",
            f"Start-up (whole process, median of {s['runs']}): `python -m workbench run "
            f"--scenario paper-case1 --controller tdc` {s['run_tdc_paper_case1_s']:.2f} s wall "
            f"({s['run_tdc_paper_case1_cpu_s']:.2f} s CPU); `import workbench.cli` "
            f"{s['import_cli_s']:.2f} s wall ({s['import_cli_cpu_s']:.2f} s CPU).",
        ]
    return lines
