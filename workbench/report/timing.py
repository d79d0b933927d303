"""Compute-time tables (Table 4, Table 8, the MPC claim) from the serial timing pass only.

The accuracy runs' own per-step times (`step_us_*`, `run_compute_s` in runs.csv) were taken with
other runs sharing the cores; they are never shown as compute times. Every number here comes
from the timing document (workbench.study.timing): a cell's first seeds, re-run serially in one
process after the accuracy runs, a warm-up and one timed run per seed (intervals over the seeds:
workbench.report.timing_seeds). Run counts and statuses beside them are
the accuracy runs' (how many seeds finished), which is not a timing.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pandas as pd

from workbench.report import intervals
from workbench.report import timing_seeds as ts
from workbench.report.blocks import fmt
from workbench.report.tables import (
    Results,
    _info_sum,
    _spec_cells,
    _status_cols,
    cell_status,
    paper_value,
)

STAT_NAMES = ("median", "mean", "p95", "p99", "max")
# a controller that solved QPs whose backend times none of them (the numpy reference backend)
SOLVER_NOT_REPORTED = "not reported (its QP backend gives no solve time)"


def solver_time_text(solver_us: float, solves: float) -> str:
    """The solver's own mean time per solve (us); "not reported", with the reason, for a
    controller that solved QPs without a time; "-" for one that solves none."""
    if math.isfinite(solver_us):
        return fmt(solver_us)
    return SOLVER_NOT_REPORTED if math.isfinite(solves) and solves > 0 else "-"


def timing_rows(res: Results) -> dict[str, dict[str, Any]]:
    """Timing rows by key (scenario digest | spec key); empty without a current pass."""
    doc = res.timing
    return {} if doc is None else {r["key"]: r for r in doc["rows"]}


def cell_timing(res: Results, cell: dict[str, Any]) -> tuple[dict[str, Any] | None, str]:
    """(the cell's timing row if it has numbers, else None; what to show instead)."""
    if cell.get("unavailable"):
        return None, "unavailable"
    if res.timing is None:
        why = res.manifest.get("settings", {}).get("timing", "")
        return None, "not timed" + (" (--no-timing)" if "no-timing" in str(why) else "")
    row = timing_rows(res).get(f"{cell['scenario_digest']}|{cell['spec_key']}")
    if row is None:
        return None, "not timed"
    if row.get("status") != "ok":
        return None, f"timing {row.get('status')}"
    return row, ""


def report_kind(res: Results) -> str:
    """'study' for a researcher's study report, 'compare' for the paper's."""
    sections = {s.get("section") for s in res.manifest.get("studies", [])}
    return "study" if sections == {"study"} else "compare"


def method_text(res: Results) -> str:
    """How every compute time in the report was measured (one paragraph)."""
    doc = res.timing
    kind = report_kind(res)
    if doc is None:
        asked = str(res.manifest.get("settings", {}).get("timing", ""))
        why = (
            f"the {kind} ran with --no-timing"
            if "no-timing" in asked
            else "no data/timing.json of this code version"
        )
        return (
            f"Compute times: not measured ({why}). The accuracy runs' own step times are not "
            "shown: they ran with other runs in parallel."
        )
    m = doc["meta"]
    if not m.get("cells"):
        if kind == "study":
            return (
                "Compute times: not measured (the study's metrics do not list step_time; add "
                "it to time each cell in the serial timing pass)."
            )
        return "Compute times: no experiment of this compare quotes one (no timed cells)."
    shared = {True: "yes", False: "no", None: "unknown"}[m.get("machine_looked_shared")]
    before, after = m.get("activity_before", {}), m.get("activity_after", {})
    over = m.get("clock_overhead_ns", {})
    reused = " (reused from an earlier compare of the same code on this machine)"
    warm = f"a warm-up over the first {_n(100 * (m.get('warmup_fraction') or 1))}% of the run"
    if any(ts.has_seeds(r) for r in doc["rows"]):
        runs = (
            f"each timed cell re-run in the closed loop, {warm} on its first seed, then "
            f"{m.get('reps')} timed runs, one per seed (its first {m.get('reps')} seeds whose "
            "accuracy runs finished ok, cycled when it has fewer), the GC paused"
        )
        seeds = (
            "; means per decision step and per simulated second with the 95% interval over "
            f"the timed seeds ({intervals.METHOD}), ratios paired by seed"
        )
    else:  # an older document: one seed, repeated
        runs = (
            f"each timed cell's first seed re-run in the closed loop, {warm}, then "
            f"{m.get('reps')} timed runs, the GC paused"
        )
        seeds = f" ({ts.NO_ENTRIES}: one seed repeated)"
    return (
        f"Compute times come only from the serial timing pass: {m.get('process')}; {runs}; "
        "per decision step wall time "
        "(perf_counter_ns) and the thread's CPU time (thread_time_ns); statistics over the "
        f"decision steps of all timed runs, run totals as the median over runs{seeds}. "
        "Clock overhead "
        f"per step (not subtracted): {_n(over.get('wall_ns'))} ns wall, "
        f"{_n(over.get('cpu_ns'))} ns CPU. CPU: {m.get('machine', {}).get('cpu')} "
        f"({m.get('machine', {}).get('cores')} cores). Machine shared: {shared} (other work "
        f"{_n(before.get('other_busy_cores'))} / {_n(after.get('other_busy_cores'))} cores "
        "before / after the pass, load average "
        f"{_n(before.get('load_1min'))} / {_n(after.get('load_1min'))}; rule: "
        f"{m.get('shared_rule')}). A CPU time well below the wall time means the thread waited "
        "(shared cores or sleeping). Timing pass wall time "
        f"{_n(m.get('wall_s'))} s" + (reused if m.get("reused") else "") + "."
    )


def _n(x: Any) -> str:
    if x is None or (isinstance(x, float) and not math.isfinite(x)):
        return "?"
    return f"{float(x):.3g}"


def run_time_table(res: Results, exp: dict[str, Any]) -> pd.DataFrame:
    """Whole-run controller time (s) per cell from the timing pass, vs the paper's."""
    rows = []
    for ci, cell in enumerate(exp["cells"]):
        st = cell_status(cell, res.cell_runs(cell))
        t, why = cell_timing(res, cell)
        paper = paper_value(res.paper, cell["paper"], None)
        row: dict[str, Any] = {"cell": ci, **cell["labels"]}
        row.update(
            {
                "compute_s": _float(t, "run_compute_s"),
                "compute_min_s": _float(t, "run_compute_min_s"),
                "compute_max_s": _float(t, "run_compute_max_s"),
                "cpu_s": _float(t, "run_cpu_s"),
                "run_wall_s": _float(t, "run_wall_s"),
                "reps": t["reps"] if t else 0,
                "timing": why,
            }
        )
        row["paper"] = paper
        row["ratio"] = row["compute_s"] / paper if np.isfinite(paper) and paper else math.nan
        row.update(_status_cols(st, cell))
        rows.append(row)
    return pd.DataFrame(rows)


def step_time_table(res: Results, exp: dict[str, Any]) -> pd.DataFrame:
    """Per decision step compute time (us) per cell from the timing pass, vs the paper's."""
    rows = []
    for ci, cell in enumerate(exp["cells"]):
        runs = res.cell_runs(cell)
        st = cell_status(cell, runs)
        t, why = cell_timing(res, cell)
        paper_ms = paper_value(res.paper, cell["paper"], None)
        row: dict[str, Any] = {"cell": ci, **cell["labels"]}
        for clock in ("wall", "cpu"):
            for s in STAT_NAMES:
                key = f"{clock}_{s}_us"
                row[key] = float(t[key]) if t else math.nan
        row.update(ts.interval_columns(t, "decision", ts.DECISION))
        row.update(ts.interval_columns(t, "per_sim_s", ts.PER_SECOND))
        row["solver_us"] = _float(t, "solver_time_us")
        row["solves"] = _info_sum(runs, "info_solves")
        row["per_sim_s_ms"] = (
            float(t["run_compute_s"]) / float(t["duration_s"]) * 1e3 if t else math.nan
        )
        # the steps between decisions (a controller deciding every Ts holds in between): their
        # mean, and their share of the time per simulated second (NaN: no holds, or an older
        # timing document)
        row["hold_mean_us"] = _float(t, "hold_mean_us")
        row["hold_per_sim_s_ms"] = _float(t, "hold_per_sim_s_ms")
        row["cpu_over_wall"] = _float(t, "cpu_over_wall")
        row["reps"] = t["reps"] if t else 0
        row["timing"] = why
        row["paper_us"] = paper_ms * 1e3
        row["ratio"] = row["wall_mean_us"] / row["paper_us"] if np.isfinite(paper_ms) else math.nan
        row["solver_failures"] = _info_sum(runs, "info_solver_failures")
        row.update(_status_cols(st, cell))
        rows.append(row)
    return pd.DataFrame(rows)


def _float(t: dict[str, Any] | None, key: str) -> float:
    value = None if t is None else t.get(key)
    return math.nan if value is None else float(value)


def claim_mpc(res: Results) -> pd.DataFrame:
    """'At least 89.5% less average calculation time than MPC': 1 - t(EnKF-TDE)/t(MPC) per
    decision step, per backend and case, from the timing pass (range: over repetitions); also
    per simulated second (the MPC decides every 0.2 s, the EnKF-TDE every 0.01 s)."""
    exp = res.experiment("table8")
    if exp is None:
        return pd.DataFrame()
    enkf = _spec_cells(exp, "enkf_tde", n_ensemble=100)
    rows = []
    for cell in exp["cells"]:
        if cell["spec"]["name"] != "mpc" or cell.get("unavailable"):
            continue
        case = cell["labels"]["case"]
        if case not in enkf:
            continue
        e, _ = cell_timing(res, enkf[case])
        m, _ = cell_timing(res, cell)
        pe = paper_value(res.paper, enkf[case]["paper"], None)
        pm = paper_value(res.paper, cell["paper"], None)
        row: dict[str, Any] = {"mpc": cell["label"], "case": case}
        row.update(_reductions(e, m))
        row["paper_table"] = (1 - pe / pm) * 100 if np.isfinite(pe) and pm else math.nan
        rows.append(row)
    return pd.DataFrame(rows)


def _reductions(e: dict[str, Any] | None, m: dict[str, Any] | None) -> dict[str, float]:
    """Percent less time of e than m, by statistic; NaN when either has no timing."""
    keys = ("step_mean", "step_lo", "step_hi", "median", "cpu_mean", "per_sim_s")
    if e is None or m is None:
        return {k: math.nan for k in keys}

    def less(a: float, b: float) -> float:
        return (1.0 - a / b) * 100 if b else math.nan

    em, mm = e["rep_wall_mean_us"], m["rep_wall_mean_us"]
    return {
        "step_mean": less(e["wall_mean_us"], m["wall_mean_us"]),
        "step_lo": less(max(em), min(mm)),  # the least favourable pair of timed runs
        "step_hi": less(min(em), max(mm)),
        "median": less(e["wall_median_us"], m["wall_median_us"]),
        "cpu_mean": less(e["cpu_mean_us"], m["cpu_mean_us"]),
        "per_sim_s": less(
            e["run_compute_s"] / e["duration_s"], m["run_compute_s"] / m["duration_s"]
        ),
    }


def step_time_lines(res: Results, exp: dict[str, Any], case: Any) -> list[tuple[str, list]]:
    """(label, percentiles 0-100 of decision-step wall time) per cell of one case, for the
    distribution figure."""
    cells = [c for c in exp["cells"] if c["labels"].get("case") == case]
    return [(c["label"], percentiles(res, c)) for c in cells]


def percentiles(res: Results, cell: dict[str, Any]) -> list[float]:
    t, _ = cell_timing(res, cell)
    return list(t.get("wall_percentiles_us", [])) if t else []


def per_second_rates(
    res: Results, cells: list[dict[str, Any]]
) -> list[tuple[str, float, float, float]]:
    """(label, mean, lo, hi) of the compute per simulated second (ms, holds included) over each
    cell's timed seeds, for the figure's like-with-like panel (NaN for an older document)."""
    return [(c["label"], *ts.seed_interval(cell_timing(res, c)[0], ts.PER_SECOND)) for c in cells]
