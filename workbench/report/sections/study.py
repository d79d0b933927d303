"""A researcher's study (renderer kind "study"): setup, mean [95% CI] per cell, the paired
comparison with the baseline, RMS vs each swept value, seed-0 trajectories and errors for
every scenario, and per-step compute-time distributions."""

from __future__ import annotations

from typing import Any

import pandas as pd

from workbench.report import figures, intervals, study_display, study_tables, sweep_text, timing
from workbench.report import timing_seeds as ts
from workbench.report.blocks import Block, Section, Writer, bullet_list, ci, fmt, para, section
from workbench.report.study_display import Column
from workbench.report.study_figures import fig_sweep
from workbench.report.tables import Results
from workbench.report.verdict_blocks import verdict_blocks


def timing_table(res: Results, study: dict[str, Any]) -> pd.DataFrame:
    """Per cell, from the serial timing pass (the cell's first seeds re-run in one process after
    the accuracy runs, one timed run each): per decision step wall and thread CPU time (us), and
    side by side the mean per decision step (us) and per simulated second (ms, holds included)
    with 95% intervals over the timed seeds and their paired ratios to the baseline's on the
    same scenario, sweep point and seeds (a controller that decides every Ts also pays the hold
    steps between its decisions). An older timing document without per-seed entries gives
    the median per simulated second with its range over repetitions and the unpaired ratio."""
    rows, timed = [], {}
    cells = study_tables.study_cells(res, study)
    for cell, g in cells:
        timed[(g["point"], g["scenario"], g["controller"])] = timing.cell_timing(res, cell)[0]
    base = study["meta"]["baseline_index"]
    for cell, g in cells:
        t, why = timing.cell_timing(res, cell)
        row: dict[str, Any] = {k: cell["labels"][k] for k in study_tables.label_names(study)}
        for clock in ("wall", "cpu"):
            for stat in timing.STAT_NAMES:
                key = f"{clock}_{stat}_us"
                row[key] = float(t[key]) if t else float("nan")
        row["per_sim_s_ms"] = _get(t, "per_sim_s_ms")
        row["per_sim_s_lo_ms"], row["per_sim_s_hi_ms"] = _rep_range(t)
        row["solver_us"] = _get(t, "solver_time_us")
        runs = res.cell_runs(cell)
        row["solves"] = float(runs["info_solves"].fillna(0).sum()) if "info_solves" in runs else 0.0
        row["hold_mean_us"] = _get(t, "hold_mean_us")
        row["hold_per_sim_s_ms"] = _get(t, "hold_per_sim_s_ms")
        row["decision_period"] = (t or {}).get("decision_period", float("nan"))
        row.update(seed_columns(t, timed.get((g["point"], g["scenario"], base))))
        row["reps"] = t["reps"] if t else 0
        row["timing"] = why
        rows.append(row)
    return pd.DataFrame(rows)


def seed_columns(t: dict[str, Any] | None, base: dict[str, Any] | None) -> dict[str, Any]:
    """Means with 95% intervals over the timed seeds and paired ratios to the baseline's, per
    decision step and per simulated second, with the unpaired ratios an older document gives."""
    out: dict[str, Any] = {}
    for prefix, key, whole in (("decision", ts.DECISION, "wall_mean_us"),
                               ("per_sim_s", ts.PER_SECOND, "per_sim_s_ms")):  # fmt: skip
        out.update(ts.interval_columns(t, prefix, key))
        out.update(ts.ratio_columns(ts.paired_ratio(t, base, key), f"{prefix}_paired"))
        ref = _get(base, whole)
        out[f"{prefix}_unpaired"] = _get(t, whole) / ref if ref and ref == ref else float("nan")
    return out


def _timed_seeds(r: Any) -> str:
    """How many seeds were timed (an older document: one, repeated)."""
    return fmt(r["decision_seeds"]) if r["decision_seeds"] else f"{fmt(r['reps'])} reps, 1 seed"


def _old_per_second(r: Any) -> str:
    """What an older timing document shows per simulated second: the median over repetitions
    of one seed and their range."""
    shown = ci(r["per_sim_s_ms"], r["per_sim_s_lo_ms"], r["per_sim_s_hi_ms"])
    return shown if shown == "-" else f"{shown} [range over reps]"


def _rep_range(t: dict[str, Any] | None) -> tuple[float, float]:
    reps = [
        float("nan") if r is None else float(r) for r in (t or {}).get("rep_per_sim_s_ms") or []
    ]
    return (min(reps), max(reps)) if reps else (float("nan"), float("nan"))


def _get(t: dict[str, Any] | None, key: str) -> float:
    value = None if t is None else t.get(key)
    return float("nan") if value is None else float(value)


def timing_blocks(res: Results, w: Writer, study: dict[str, Any]) -> list[Block]:
    table = timing_table(res, study)
    if table.empty:
        return []
    labels = study_tables.label_names(study)
    base = study["meta"]["baseline"]
    # the mean per decision step has its own column, with its interval
    stats = [f"wall_{s}_us" for s in timing.STAT_NAMES if s != "mean"]
    stats += ["cpu_mean_us", "cpu_median_us"]
    head = [
        *study_display.label_heads(study, labels),
        "per decision step, mean (us) [95% CI over timed seeds]",
        "per simulated s, holds included (ms) [95% CI over timed seeds]",
        f"per decision step / {base} [95% CI, paired]",
        f"per simulated s / {base} [95% CI, paired]",
        *(f"decision step {c.replace('_us', ' (us)').replace('_', ' ')}" for c in stats),
        "solver's own time (us)",
        "hold step mean (us)",
        "of which holds (ms)",
        "timed seeds",
    ]
    rows = [
        study_display.label_cells(study, labels, r)
        + [r["timing"] or ts.interval_text(r, "decision", fmt(r["wall_mean_us"]))]
        + [r["timing"] or ts.interval_text(r, "per_sim_s", _old_per_second(r))]
        + [r["timing"] or ts.ratio_text(r, "decision_paired", r["decision_unpaired"])]
        + [r["timing"] or ts.ratio_text(r, "per_sim_s_paired", r["per_sim_s_unpaired"])]
        + [r["timing"] or fmt(r[c]) for c in stats]
        + [r["timing"] or timing.solver_time_text(r["solver_us"], r["solves"])]
        + [r["timing"] or fmt(r["hold_mean_us"]), r["timing"] or fmt(r["hold_per_sim_s_ms"])]
        + [r["timing"] or _timed_seeds(r)]
        for _, r in table.iterrows()
    ]
    note = (
        "A decision step is one call of step() that decides (every step for a law that decides "
        "every T; every Ts / T steps for an MPC). Per simulated second sums every step, holds "
        "included, so controllers that decide at different rates compare like with like. Each "
        "timed run is a distinct seed of the cell; the means have the 95% interval over those "
        f"seeds ({intervals.METHOD}), and the ratios to {base} pair the runs by seed "
        f"({intervals.RATIO_METHOD})."
    )
    return [
        para(timing.method_text(res)),
        para(note),
        w.table("study_timing", "Compute time (serial timing pass)", head, rows, table),
    ]


def render(res: Results, w: Writer, study: dict[str, Any]) -> list[Section]:
    meta = study["meta"]
    table = study_tables.summary_table(res, study)
    paired = study_tables.paired_table(res, study)
    data = study_tables.study_data(res, study)
    labels = study_tables.label_names(study)
    one_seed = len(meta["seeds"]) < 2
    # the page's header holds the title and the description: the setup lists the settings only
    setup: list[Block] = [bullet_list(_setup_items(meta))]
    results: list[Block] = [
        para(
            "Mean over the seeds that finished ok; failed or diverged runs are never averaged "
            "(the runs column counts them). "
            + (
                ONE_SEED_NOTE
                if one_seed
                else f"95% interval of the mean: {intervals.METHOD} for a positive metric, "
                "the t-interval for a signed one."
            )
        )
    ]
    ci_head = "" if one_seed else " [95% CI]"
    if not table.empty:
        columns = [Column(c, m.unit, m.lower_is_better) for m, c in data.columns()]
        (head, rows), (all_head, all_rows), note = study_display.summary_tables(
            table, study, labels, columns
        )
        big = len(rows) > study_display.HEADLINE_ROWS
        results.append(w.table("study_summary", study["title"], head, rows, table, note, big))
        if len(all_head) > len(head):
            results.append(
                w.table(
                    "study_summary_axes",
                    "Every metric column (per axis)",
                    all_head,
                    all_rows,
                    table,
                    fold=True,
                )
            )
    if "step_time" in meta["metrics"]:
        results += timing_blocks(res, w, study)
    comparison: list[Block] = [
        para(
            f"Every controller against the baseline {meta['baseline']} on the same scenario, "
            "sweep point and seeds (common random numbers: the same noise realisation), over "
            "the seeds where both runs finished ok. A positive metric is compared by its ratio "
            f"controller / baseline: {intervals.RATIO_METHOD}; a signed one by its difference "
            f"controller - baseline: {intervals.DIFFERENCE_METHOD}."
            + (f" {ONE_SEED_NOTE}" if one_seed else "")
        )
    ]
    if not paired.empty:
        head = [
            *study_display.label_heads(study, labels),
            "metric",
            f"ratio{ci_head}",
            f"difference{ci_head}",
            "better on seeds",
            "p",
        ]
        rows = [
            study_display.label_cells(study, labels, r)
            + [r["metric"]]
            + (
                [r["reason"], r["reason"]]
                if r["reason"]
                else [
                    ci(r["ratio_mean"], r["ratio_lo"], r["ratio_hi"]),
                    ci(r["diff_mean"], r["diff_lo"], r["diff_hi"]),
                ]
            )
            + [f"{r['n_better']}/{r['pairs']}", fmt(r["p_value"])]
            for _, r in paired.iterrows()
        ]
        comparison.append(
            w.table("study_paired", f"Paired with {meta['baseline']}", head, rows, paired)
        )
    else:
        comparison.append(para("Only the baseline ran: nothing to compare."))
    return [
        section("study_verdict", "Verdict", verdict_blocks(res, w, study)),
        section("study_setup", "Setup", setup),
        section("study_results", "Results", results),
        section("study_comparison", "Comparison with the baseline", comparison),
        section("study_figures", "Figures", _figures(res, w, study, table)),
    ]


ONE_SEED_NOTE = (
    "One seed per cell: no 95% interval (it needs at least 2 seeds; give the study more seeds)."
)


def _setup_items(meta: dict[str, Any]) -> list[str]:
    seeds = meta["seeds"]
    items = [
        f"study file: {meta['file']}; {len(seeds)} seeds per cell ({_seeds(seeds)})"
        + ("; QUICK mode: runs shortened to a tenth (smoke test only)" if meta["quick"] else ""),
        f"scenarios: {', '.join(meta['scenarios'])}",
        f"controllers: {', '.join(meta['controllers'])}; baseline: {meta['baseline']}",
        f"metrics: {', '.join(meta['metrics'])}",
    ]
    if meta.get("steady_start") is not None:
        items.append(f"steady-state window: t >= {meta['steady_start']:g} s in every scenario")
    for s in meta["sweeps"]:
        items.append(f"sweep {s['field']}: {', '.join(map(str, s['values']))}")
    if not meta["sweeps"]:
        items.append("no sweeps")
    return items


def _seeds(seeds: list[int]) -> str:
    if seeds == list(range(len(seeds))):
        return f"0..{len(seeds) - 1}"
    return ", ".join(map(str, seeds))


def _figures(res: Results, w: Writer, study: dict[str, Any], table: pd.DataFrame) -> list[Block]:
    meta = study["meta"]
    blocks: list[Block] = []
    data = study_tables.study_data(res, study)
    shown = [m.name for m in data.metrics]
    metric = "rms_steady" if "rms_steady" in shown else (shown[0] if shown else "")
    if not table.empty and metric:
        for i, s in enumerate(meta["sweeps"]):
            title = f"{metric} vs {sweep_text.axis_label(s['field'], s['values'])}: mean" + (
                ", 95% CI" if len(meta["seeds"]) >= 2 else ""
            )
            columns = study_tables.metric_columns(metric, data.metrics)
            fig = fig_sweep(table, s["field"], s["values"], columns, title)
            blocks.append(w.figure(f"study_sweep_{i + 1}", fig, title))
    cells = study_tables.study_cells(res, study)
    first = [(c, g) for c, g in cells if g["point"] == 0]
    point = ", ".join(
        sweep_text.point_text(s["field"], s["values"], s["values"][0]) for s in meta["sweeps"]
    )  # the first sweep point
    where = f" at {point}" if point else ""
    seed0 = f"seed {meta['seeds'][0]}"
    panels = []
    for j, label in enumerate(meta["scenarios"]):
        lines = [(c["label"], res.trace(c)) for c, g in first if g["scenario"] == j]
        panels.append((label, lines))
    if panels:
        title = f"Trajectories, {seed0}{where}"
        blocks.append(w.figure("study_trajectories", figures.fig_3d_panels(panels, title), title))
        title = f"Tracking error vs time, {seed0}{where}"
        blocks.append(w.figure("study_errors", figures.fig_errors(panels, title), title))
        timed = [c for c, g in first if g["scenario"] == 0]
        lines = [(c["label"], timing.percentiles(res, c)) for c in timed]
        if any(len(p) for _, p in lines):
            title = f"Compute time (serial timing pass), {panels[0][0]}{where}"
            drawn = figures.fig_step_time(lines, title, timing.per_second_rates(res, timed))
            blocks.append(w.figure("study_step_time", drawn, title))
    return blocks
