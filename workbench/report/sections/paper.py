"""The paper study's report sections: what reproduces, the headline claims, the paper's tables
and figures, and the readings the paper leaves open (renderer kind "paper")."""

from __future__ import annotations

from typing import Any

import numpy as np
import pandas as pd

from workbench.report import glance, tables, timing
from workbench.report.blocks import (
    CHECK,
    Block,
    Section,
    Writer,
    bullet_list,
    ci,
    fmt,
    glance_figure,
    heading,
    para,
    section,
)
from workbench.report.experiment_display import experiment_blocks, label_columns
from workbench.report.experiment_tables import build_table
from workbench.report.intervals import METHOD as INTERVAL_METHOD
from workbench.report.sections import audit
from workbench.report.yardsticks import RANGE_TEXT
from workbench.study.results import atomic_write_text

# --- summary, claims, findings --------------------------------------------------------------------


def _pct_range(values: pd.Series) -> str:
    v = values.astype(float)
    v = v[np.isfinite(v)]
    return "-" if v.empty else f"{v.min():.1f}% to {v.max():.1f}%"


def claims_blocks(res: tables.Results, w: Writer) -> list[Block]:
    claims = tables.paper_claims().set_index("claim")
    blocks: list[Block] = []
    tdc = tables.claim_tdc(res)
    if not tdc.empty:
        c = claims.loc["rms_vs_tdc"]
        blocks.append(
            para(
                f"Claim: \u201c{c['text']}\u201d ({c['source']}). Ours, 1 - RMS(EnKF-TDE)/RMS(TDC) "
                "per seed on common random numbers, mean over seeds per (case, axis): "
                f"whole run {_pct_range(tdc['whole_mean'])}, steady state "
                f"{_pct_range(tdc['steady_mean'])}. The paper's own Table 5 gives "
                f"{_pct_range(tdc['paper_table'])}."
            )
        )
        worst = (
            tdc.loc[tdc["paper_table"].astype(float).idxmin()]
            if tdc["paper_table"].notna().any()
            else None
        )
        if worst is not None:
            blocks.append(
                para(
                    f"The smallest improvement in the paper's own Table 5 is case {worst['case']} "
                    f"{worst['axis']}: {worst['paper_table']:.1f}%, outside the claimed "
                    f"{c['low']:g}-{c['high']:g}% range."
                )
            )
        cols = ["case", "axis", "whole run (%) [95% CI]", "steady (%) [95% CI]", "paired seeds"]
        cols.append("paper Table 5 (%)")
        rows = [
            [
                fmt(r["case"]),
                r["axis"],
                ci(r["whole_mean"], r["whole_lo"], r["whole_hi"]),
                ci(r["steady_mean"], r["steady_lo"], r["steady_hi"]),
                fmt(r["whole_pairs"]),
                fmt(r["paper_table"]),
            ]
            for _, r in tdc.iterrows()
        ]
        blocks.append(w.table("claim_tdc", "EnKF-TDE vs TDC: RMS reduction", cols, rows, tdc))
    mpc = timing.claim_mpc(res)
    if not mpc.empty and mpc["step_mean"].astype(float).isna().all():
        c = claims.loc["time_vs_mpc"]
        blocks.append(
            para(
                f"Claim: \u201c{c['text']}\u201d ({c['source']}). Not checked: no cell of it "
                "has a compute time from the timing pass. " + timing.method_text(res)
            )
        )
    elif not mpc.empty:
        c = claims.loc["time_vs_mpc"]
        blocks.append(
            para(
                f"Claim: \u201c{c['text']}\u201d ({c['source']}). Ours, 1 - t(EnKF-TDE)/t(MPC) "
                "per decision step (negative: the EnKF-TDE takes longer), over backends and "
                f"cases: {_pct_range(mpc['step_mean'])} with mean step times (the paper's "
                "'average', sensitive to rare slow steps), "
                f"{_pct_range(mpc['median'])} with medians, {_pct_range(mpc['cpu_mean'])} with "
                "mean thread CPU times; per simulated second (the MPC decides every 0.2 s, the "
                f"EnKF-TDE every 0.01 s): {_pct_range(mpc['per_sim_s'])}. "
                f"The paper's own Table 8 gives {_pct_range(mpc['paper_table'])}. Every "
                "backend solves the same QP, so the spread over backends is one of our "
                "implementations (cvxpy adds a modelling layer to every solve), not of MPC "
                "against EnKF-TDE as algorithms."
            )
        )
        blocks.append(para(timing.method_text(res)))
        cols = ["MPC", "case", "mean per step (%) [range over timed runs]", "median per step (%)"]
        cols += ["CPU mean per step (%)", "per simulated s (%)", "paper Table 8 (%)"]
        rows = [
            [
                r["mpc"],
                fmt(r["case"]),
                ci(r["step_mean"], r["step_lo"], r["step_hi"]),
                fmt(r["median"]),
                fmt(r["cpu_mean"]),
                fmt(r["per_sim_s"]),
                fmt(r["paper_table"]),
            ]
            for _, r in mpc.iterrows()
        ]
        blocks.append(
            w.table("claim_mpc", "EnKF-TDE vs MPC: compute-time reduction", cols, rows, mpc)
        )
    elif res.experiment("table8") is not None:
        blocks.append(para("The MPC claim cannot be checked: no MPC run finished (see Failures)."))
    return blocks


def _spec_matches(cell: dict[str, Any], name: str, options: dict[str, Any]) -> bool:
    """Is the cell's controller spec `name` with (at least) these options?"""
    return tables.spec_has(cell["spec"], name, options)


def _cell_means(
    res: tables.Results, exp_name: str, col: str, name: str, case: int | None = None, **options: Any
) -> dict[str, float]:
    """Mean of `col` (per axis) over the ok runs of the first cell whose controller spec is
    `name` with `options` (and noise case `case`): selected by spec, never by display label."""
    exp = res.experiment(exp_name)
    if exp is None:
        return {}
    for cell in exp["cells"]:
        if _spec_matches(cell, name, options) and case in (None, cell["labels"].get("case")):
            ok = tables._ok(res.cell_runs(cell))
            if ok.empty:
                return {}
            return {a: float(ok[f"{col}_{a}"].mean()) for a in tables.AXES}
    return {}


def _xyz(d: dict[str, float]) -> str:
    return "(" + ", ".join(fmt(d[a], 3) for a in tables.AXES) + ") m"


def findings(res: tables.Results) -> list[str]:
    """Plain sentences with numbers computed from the runs and the paper's tables."""
    out: list[str] = []
    paper = res.paper
    t3 = paper[(paper["table"] == "table3") & (paper["axis"] == "z")]["value"].astype(float)
    if len(t3):
        out.append(
            f"The paper's EnKF-TDE heave RMS is {t3.min():.4g}-{t3.max():.4g} m in all nine "
            "(N, noise case) cells of Table 3, although the heave measurement variance R_z "
            "ranges from 0.04 to 1.0: its numbers barely depend on the noise."
        )
    free = _cell_means(res, "reading_noise_free", "rms_whole", "tdc", estimator="raw")
    p_enkf = {
        a: tables.paper_value(paper, T_paper("table5", "enkf_tde", 1, 100), a) for a in tables.AXES
    }
    if free and all(np.isfinite(list(p_enkf.values()))):
        out.append(
            f"Without any noise, TDC's whole-run RMS (x, y, z) is {_xyz(free)}: the deterministic "
            f"start-up transient alone. The paper's EnKF-TDE (case 1) reports {_xyz(p_enkf)}, "
            f"i.e. {fmt(p_enkf['y'] / free['y'], 3)}x the transient in y and "
            f"{fmt(p_enkf['z'] / free['z'], 3)}x in z. A noisy run cannot have less error than "
            "the noise-free transient unless the RMS window excludes it."
        )
    ours = _cell_means(res, "table5", "rms_whole", "enkf_tde", 1, n_ensemble=100)
    ours_ss = _cell_means(res, "table5", "rms_steady", "enkf_tde", 1, n_ensemble=100)
    if ours and ours_ss:
        out.append(
            f"Our EnKF-TDE (realizable tde forecast), case 1: whole-run {_xyz(ours)}, steady "
            f"{_xyz(ours_ss)} against the paper's {_xyz(p_enkf)}."
        )
    orc = _cell_means(res, "reading_forecast", "rms_whole", "enkf_tde", 1, forecast="oracle")
    if orc:
        out.append(
            f"With eq. (41) read literally (the forecast uses the simulator's true velocity, "
            f"which no real filter has), case 1 whole-run RMS becomes {_xyz(orc)}."
        )
    lin = _cell_means(res, "table5", "rms_whole", "linear", 1, form="pd")
    p_lin = {a: tables.paper_value(paper, T_paper("table5", "linear", 1), a) for a in ("x", "y")}
    if lin and all(np.isfinite(list(p_lin.values()))):
        out.append(
            f"The linear controller read as a plain PD in force units gives whole-run x "
            f"{fmt(lin['x'], 3)} m, y {fmt(lin['y'], 3)} m in case 1 against the paper's "
            f"{fmt(p_lin['x'], 3)} / {fmt(p_lin['y'], 3)} m."
        )
    for exp_name, name, option, label in (
        ("reading_tdc", "tdc", {"reading": "literal"}, "eq. (15) literal"),
        ("reading_forecast", "enkf_tde", {"forecast": "printed"}, "printed eq. (45)"),
    ):
        exp = res.experiment(exp_name)
        if exp is None:
            continue
        cells = [c for c in exp["cells"] if _spec_matches(c, name, option)]
        runs = pd.concat([res.cell_runs(c) for c in cells]) if cells else pd.DataFrame()
        if len(runs):
            div = runs[runs["status"] == "diverged"]
            times = div["fail_time"].astype(float)
            when = f" at t = {times.min():.3g}-{times.max():.3g} s" if len(times) else ""
            out.append(f"{label}: {len(div)} of {len(runs)} runs diverged{when}.")
    return out


def T_paper(table: str, controller: str, case: int, n: int | None = None) -> dict[str, Any]:
    return {"table": table, "controller": controller, "noise_case": case, "ensemble_N": n}


def glance_blocks(res: tables.Results, w: Writer) -> list[Block]:
    """The at-a-glance figure and its sentences: the first thing the page shows."""
    points = glance.glance_points(res)
    if points.empty:
        return [para(s) for s in glance.glance_sentences(points)]
    atomic_write_text(w.out / "tables" / "glance.csv", points.to_csv(index=False))
    w.tables.append("glance")
    caption = (
        "Every paper value: ours (mean over seeds) against the paper's, log-log; circles RMS "
        "(each distinct value once, on the window the paper states, the bar our seed range), "
        "squares compute time (data: tables/glance.csv)"
    )
    figure = w.figure("glance", glance.glance_figure(points), caption)
    return [glance_figure(figure, glance.glance_sentences(points))]


def summary_blocks(res: tables.Results, w: Writer) -> list[Block]:
    blocks: list[Block] = glance_blocks(res, w)
    blocks += [
        para(
            f"A paper value counts as reproduced when our mean over seeds is within "
            f"{tables.AGREE_LOW:g}-{tables.AGREE_HIGH:g} of it (marked {CHECK.strip()} in the "
            "tables). The 95% CIs are intervals of that mean: they say whether our mean could "
            "differ by seed luck, not whether one run could give the paper's number. The "
            "paper's numbers look like single runs, so each is also set against our per-seed "
            f"spread, {RANGE_TEXT}. RMS intervals: {INTERVAL_METHOD}."
        )
    ]
    blocks += audit.yardstick_blocks(res, w)
    blocks.append(
        para(
            "Per experiment, both windows, every table's values counted (a value printed in "
            "several tables counts in each):"
        )
    )
    rows_all = []
    for exp in res.experiments():
        if exp["kind"] != "rms" or not exp["cells"] or not exp.get("verdict", True):
            continue
        table = build_table(res, exp)
        group = label_columns(exp)[0]
        v = tables.verdicts(table, group)
        for _, r in v.iterrows():
            rows_all.append([exp["name"], fmt(r[group])] + [fmt(x) for x in r.iloc[1:]])
    if rows_all:
        cols = ["experiment", "rows", "paper values", "whole reproduces", "whole ours/paper"]
        cols += ["steady reproduces", "steady ours/paper", "no value (failed/diverged)"]
        blocks.append(w.table("verdicts", "What reproduces", cols, rows_all, None, fold=False))
    blocks.append(bullet_list(findings(res)))
    return blocks


def render(res: tables.Results, w: Writer, study: dict[str, Any]) -> list[Section]:
    """The paper's sections, in report order."""
    sections = [
        section("summary", "What reproduces and what does not", summary_blocks(res, w)),
        section("claims", "The paper's headline claims, recomputed", claims_blocks(res, w)),
    ]
    paper_blocks: list[Block] = []
    for exp in res.study_experiments(study, "paper"):
        paper_blocks.append(heading(f"{exp['paper_ref']}: {exp['title']}", exp["name"]))
        paper_blocks += experiment_blocks(res, exp, w)
    sections.append(section("tables", "The paper's tables and figures", paper_blocks))
    reading: list[Block] = [
        para(
            "Each reading the paper leaves open, the option used for the tables above (first row "
            "of each table) and what the numbers become under the alternatives."
        )
    ]
    for exp in res.study_experiments(study, "reading"):
        reading.append(heading(exp["title"], exp["name"]))
        reading += experiment_blocks(res, exp, w)
        reading += audit.closer_blocks(res, exp)
    reading += audit.window_blocks(res, w)
    sections.append(section("reproducing", "Reproducing the paper", reading))
    sections.insert(2, audit.unsettled_section(res, w))
    return sections
