"""The benchmark's targets: each measured figure beside its limit, and whether it is met.

Limits are what the project asked of this code on a 2-core machine; a `floor` beside a limit is
what no implementation can beat here (measured in the same run), so a limit under it is out of
reach on this machine rather than missed by the code.
"""

from __future__ import annotations

import math
from typing import Any

from workbench.cli.bench_batch import batch_targets
from workbench.cli.bench_scale import scale_targets
from workbench.cli.bench_search import search_targets
from workbench.cli.bench_store import store_targets

TARGETS_US = {
    "enkf_tde_median": 8.0,
    "enkf_tde_mean": 10.0,
    "mpc_casadi_daqp_median": 12.0,
    "mpc_osqp_median": 30.0,
}
TARGET_RUN_S = 0.25
# the EnKF-TDE step against its random-number floor (the draws alone, measured in the same run):
# what the project asks of the filter's own work, however fast this machine draws
TARGET_ENKF_MEDIAN_OVER_FLOOR = 1.5
TARGET_ENKF_MEAN_OVER_FLOOR = 1.8
TARGET_ENKF_MEAN_OVER_MEDIAN = 1.3  # no rare long steps: the mean step near the typical one
TARGET_ENKF_MAX_US = 500.0
TARGET_STARTUP_S = 0.6
TARGET_STUDY_S = 120.0  # examples/studies/benchmark.toml: 3 scenarios x 6 controllers x 20 seeds


def check_targets(result: dict[str, Any]) -> list[dict[str, Any]]:
    """Each target with the measured value and whether it is met on this machine, this run."""
    out = []
    runs = {row["controller"]: row for row in result.get("runs", [])}
    timed = {row["controller"]: row for row in result.get("timing", []) if "wall_mean_us" in row}
    enkf = runs.get("enkf_tde (N=100, fast)")
    if enkf:
        out.append(target("EnKF-TDE N=100 median step (us)", enkf.get("median_us"),
                           TARGETS_US["enkf_tde_median"]))  # fmt: skip
        out.append(target("EnKF-TDE N=100 mean step (us)", enkf.get("mean_us"),
                           TARGETS_US["enkf_tde_mean"]))  # fmt: skip
    t_enkf = timed.get("enkf_tde (N=100, fast)")
    draw = step_floor_us(result)
    if t_enkf:
        median, mean = t_enkf["wall_median_us"], t_enkf["wall_mean_us"]
        out.append(target("EnKF-TDE N=100 timing-pass median step (us)", median,
                           TARGETS_US["enkf_tde_median"], draw))  # fmt: skip
        out.append(target("EnKF-TDE N=100 timing-pass mean step (us)", mean,
                           TARGETS_US["enkf_tde_mean"], draw))  # fmt: skip
        if draw:
            out.append(target("EnKF-TDE N=100 timing-pass median / floor", median / draw,
                               TARGET_ENKF_MEDIAN_OVER_FLOOR))  # fmt: skip
            out.append(target("EnKF-TDE N=100 timing-pass mean / floor", mean / draw,
                               TARGET_ENKF_MEAN_OVER_FLOOR))  # fmt: skip
        out.append(target("EnKF-TDE N=100 timing-pass mean / median",
                           mean / median, TARGET_ENKF_MEAN_OVER_MEDIAN))  # fmt: skip
        out.append(target("EnKF-TDE N=100 timing-pass longest step after the first (us)",
                           t_enkf.get("wall_max_after_first_us"), TARGET_ENKF_MAX_US))  # fmt: skip
    if enkf and result["run_duration_s"] == 100.0:
        out.append(target("EnKF-TDE 100-s run wall (s)", enkf.get("run_wall_s"), TARGET_RUN_S))
        drawn = runs.get("enkf_tde (N=100, drawn_statistics)", {})
        out.append(
            target(
                "EnKF-TDE (drawn_statistics) 100-s run wall (s)",
                drawn.get("run_wall_s"),
                TARGET_RUN_S,
            )
        )
    mpc = [row for row in result.get("mpc", []) if "step_median_us" in row]
    if mpc:
        daqp = [row for row in mpc if row["name"] == "casadi-daqp"]
        if daqp:
            out.append(target("MPC casadi-daqp median step (us)", daqp[0]["step_median_us"],
                               TARGETS_US["mpc_casadi_daqp_median"]))  # fmt: skip
        fastest = min(mpc, key=lambda row: row["step_median_us"])
        out.append(
            target(f"MPC fastest median step (us) [{fastest['name']}]", fastest["step_median_us"],
                    TARGETS_US["mpc_casadi_daqp_median"])
        )  # fmt: skip
        osqp = [row for row in mpc if row["backend"] == "osqp"]
        if osqp:
            out.append(target("MPC OSQP direct median step (us)", osqp[0]["step_median_us"],
                               TARGETS_US["mpc_osqp_median"]))  # fmt: skip
    start = result.get("startup")
    if start:
        out.append(target("whole-process run, TDC paper-case1 (s)",
                           start.get("run_tdc_paper_case1_s"), TARGET_STARTUP_S))  # fmt: skip
        out.append(target("whole-process run, TDC paper-case1, CPU (s)",
                           start.get("run_tdc_paper_case1_cpu_s"), TARGET_STARTUP_S))  # fmt: skip
    batch = result.get("batch")
    for name, value, limit, at_most, floor in batch_targets(batch) if batch else []:
        row = target(name, value, limit, floor)
        if not at_most:  # a speed-up: at least the limit
            row["met"] = bool(value is not None and math.isfinite(value) and value >= limit)
        out.append(row)
    store = result.get("store")
    if store and not result.get("quick"):
        out += [target(name, value, limit) for name, value, limit in store_targets(store)]
    search = result.get("search")
    if search and not result.get("quick"):
        out += [target(name, value, limit) for name, value, limit in search_targets(search)]
    scale = result.get("scale")
    if scale and not result.get("quick"):
        out += [target(name, value, limit) for name, value, limit in scale_targets(scale)]
    return out


def step_floor_us(result: dict[str, Any]) -> float | None:
    """The median time of one EnKF step's draws, from this run (the timing section measures it
    next to the steps it is a floor of; the batch section measures its own)."""
    for where in (result, result.get("batch", {})):
        value = where.get("rng_floor", {}).get("step_draw_median_us")
        if value:
            return value
    return None


def target(name: str, value: float | None, limit: float, floor: float | None = None) -> dict:
    """A target row; `floor`, where known, is what no implementation can beat on this machine
    (the random draws the streams fix), so a limit below it is out of reach here; `ratio` is
    the measured value over that floor."""
    ok = value is not None and math.isfinite(value) and value <= limit
    ratio = value / floor if floor and value is not None else None
    row = {"target": name, "measured": value, "limit": limit, "met": bool(ok), "floor": floor}
    return {**row, "ratio": ratio}
