"""`python -m workbench report`: render reports/ from data/ (no simulation), and the renderer
that `compare` calls.

Outputs: index.html (Jinja2, autoescape on: every controller name, option and error message is
escaped), figures/*.svg (byte-identical on rerun), tables/*.csv (numbers) and tables/*.md (the
same table as shown). Each file is written atomically.

The section "Beyond the paper" comes from `workbench.report.beyond.section(results) -> dict`,
rendered after the generic tables of the experiments whose `section == "beyond"`:
    {"title": str,
     "paragraphs": [str, ...],                                   # plain text, escaped
     "tables": [{"name": str, "title": str, "frame": DataFrame, "note": str}, ...],
     "figures": [{"name": str, "title": str, "figure": matplotlib.figure.Figure}, ...]}
Tables go to tables/beyond_<name>.csv|.md, figures to figures/beyond_<name>.svg (use
`workbench.report.figures.new_figure`).
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
from jinja2 import Environment, FileSystemLoader, StrictUndefined

from workbench.report import beyond as beyond_section
from workbench.report import figures as F
from workbench.report import tables as T
from workbench.report import timing as TM
from workbench.study.results import atomic_write_text

TEMPLATES = Path(__file__).resolve().parent / "templates"
TM_KINDS = ("run_time", "step_time")  # tables whose numbers come from the timing pass
CHECK = " ✓"  # marks a value that reproduces the paper's (see tables.agrees)


# --- formatting -----------------------------------------------------------------------------------


def fmt(x: Any, digits: int = 4) -> str:
    if x is None or (isinstance(x, float) and not math.isfinite(x)):
        return "-"
    if isinstance(x, (int, np.integer)) and not isinstance(x, bool):
        return str(int(x))
    if isinstance(x, (float, np.floating)):
        return f"{float(x):.{digits}g}"
    return str(x)


def ci(mean: float, lo: float, hi: float) -> str:
    if not np.isfinite(mean):
        return "-"
    if not (np.isfinite(lo) and np.isfinite(hi)):
        return fmt(mean)
    return f"{fmt(mean)} [{fmt(lo)}, {fmt(hi)}]"


def ratio(r: float, agree: Any) -> str:
    if not np.isfinite(r):
        return "-"
    return f"{r:.3g}" + (CHECK if agree is True else "")


def markdown(columns: list[str], rows: list[list[str]]) -> str:
    def esc(s: str) -> str:
        return str(s).replace("|", "\\|").replace("\n", " ")

    out = ["| " + " | ".join(esc(c) for c in columns) + " |"]
    out.append("|" + "|".join("---" for _ in columns) + "|")
    out += ["| " + " | ".join(esc(c) for c in row) + " |" for row in rows]
    return "\n".join(out) + "\n"


# --- display tables -------------------------------------------------------------------------------


def label_columns(exp: dict[str, Any]) -> list[str]:
    return list(exp["cells"][0]["labels"]) if exp["cells"] else []


def display_rms(df: pd.DataFrame, labels: list[str]) -> tuple[list[str], list[list[str]]]:
    steady = df["steady_from_s"].iloc[0] if len(df) else math.nan
    cols = [*labels, "axis", "whole-run RMS (m) [95% CI]", f"steady t>={fmt(steady)} s RMS (m)"]
    cols += ["paper (m)", "ours/paper whole", "ours/paper steady", "runs"]
    show_fail = bool(np.nansum(df["solver_failures"].astype(float)) > 0) if len(df) else False
    if show_fail:
        cols.append("MPC solver failures")
    rows = []
    for _, r in df.iterrows():
        nov = r["no_value"]
        row = [fmt(r[c]) for c in labels] + [r["axis"]]
        row.append(nov or ci(r["whole_mean"], r["whole_lo"], r["whole_hi"]))
        row.append(nov or ci(r["steady_mean"], r["steady_lo"], r["steady_hi"]))
        row.append(fmt(r["paper"]))
        row.append(ratio(r["ratio_whole"], r["agree_whole"]))
        row.append(ratio(r["ratio_steady"], r["agree_steady"]))
        row.append(r["status"] + ("; uses true velocity (oracle)" if r["oracle"] else ""))
        if show_fail:
            row.append(fmt(r["solver_failures"]))
        rows.append(row)
    return cols, rows


def display_run_time(df: pd.DataFrame, labels: list[str]) -> tuple[list[str], list[list[str]]]:
    cols = [*labels, "controller time per run (s) [min, max over timed runs]"]
    cols += ["thread CPU per run (s)", "run wall time (s)", "paper (s)", "ours/paper"]
    cols += ["accuracy runs"]
    rows = []
    for _, r in df.iterrows():
        nov = r["no_value"] or r["timing"]
        rows.append(
            [fmt(r[c]) for c in labels]
            + [
                nov or ci(r["compute_s"], r["compute_min_s"], r["compute_max_s"]),
                nov or fmt(r["cpu_s"]),
                nov or fmt(r["run_wall_s"]),
                fmt(r["paper"]),
                ratio(r["ratio"], None),
                r["status"],
            ]
        )
    return cols, rows


def display_step_time(df: pd.DataFrame, labels: list[str]) -> tuple[list[str], list[list[str]]]:
    cols = [*labels, "mean per step (us)", "median (us)", "p95 (us)", "p99 (us)", "max (us)"]
    cols += ["CPU mean (us)", "CPU median (us)", "solver's own time (us)"]
    cols += ["per simulated s (ms)", "paper (us)", "ours/paper", "solver failures"]
    cols += ["accuracy runs"]
    rows = []
    for _, r in df.iterrows():
        nov = r["no_value"] or r["timing"]
        rows.append(
            [fmt(r[c]) for c in labels]
            + [nov or fmt(r[f"wall_{s}_us"]) for s in ("mean", "median")]
            + [nov or fmt(r[f"wall_{s}_us"]) for s in ("p95", "p99", "max")]
            + [nov or fmt(r["cpu_mean_us"]), nov or fmt(r["cpu_median_us"])]
            + [
                nov or fmt(r["solver_us"]),
                nov or fmt(r["per_sim_s_ms"]),
                fmt(r["paper_us"]),
                ratio(r["ratio"], None),
                fmt(r["solver_failures"]),
                r["status"],
            ]
        )
    return cols, rows


DISPLAY = {"rms": display_rms, "run_time": display_run_time, "step_time": display_step_time}
BUILDERS = {"rms": T.rms_table, "run_time": TM.run_time_table, "step_time": TM.step_time_table}


def build_table(res: T.Results, exp: dict[str, Any]) -> pd.DataFrame | None:
    """An experiment's numeric table: RMS from the runs, compute times from the timing pass."""
    builder = BUILDERS.get(exp["kind"])
    return None if builder is None else builder(res, exp)


def frame_display(df: pd.DataFrame) -> tuple[list[str], list[list[str]]]:
    """Any DataFrame as strings (beyond tables, failures, verdicts)."""
    return [str(c) for c in df.columns], [[fmt(v) for v in row] for row in df.itertuples(False)]


# --- the writer -----------------------------------------------------------------------------------


class Writer:
    """Collects blocks for the HTML and writes tables/figures files as it goes."""

    def __init__(self, out: Path) -> None:
        self.out = out
        self.figures: list[str] = []
        self.tables: list[str] = []

    def table(self, name: str, title: str, cols, rows, numeric: pd.DataFrame | None, note=""):
        md = markdown(cols, rows)
        atomic_write_text(self.out / "tables" / f"{name}.md", f"# {title}\n\n{md}")
        frame = numeric if numeric is not None else pd.DataFrame(rows, columns=cols)
        atomic_write_text(self.out / "tables" / f"{name}.csv", frame.to_csv(index=False))
        self.tables.append(name)
        return {
            "kind": "table",
            "title": title,
            "columns": cols,
            "rows": rows,
            "note": note,
            "csv": f"tables/{name}.csv",
            "md": f"tables/{name}.md",
        }

    def figure(self, name: str, fig: Any, caption: str) -> dict[str, Any]:
        F.save_svg(fig, self.out / "figures" / f"{name}.svg")
        self.figures.append(name)
        return {"kind": "figure", "src": f"figures/{name}.svg", "caption": caption}


def para(text: str) -> dict[str, Any]:
    return {"kind": "para", "text": text}


def experiment_blocks(res: T.Results, exp: dict[str, Any], w: Writer) -> list[dict[str, Any]]:
    """The generic table (and bar chart) of one experiment, plus its paper figures."""
    blocks: list[dict[str, Any]] = []
    labels = label_columns(exp)
    head = f"{exp['paper_ref']}. "
    if exp.get("paper_rms"):
        head += f"The paper's RMS: {exp['paper_rms']}. "
    if exp.get("note"):
        head += exp["note"]
    blocks.append(para(head))
    if exp["kind"] in TM_KINDS:
        blocks.append(para(TM.method_text(res)))
    numeric = build_table(res, exp)
    if numeric is not None and exp["cells"]:
        cols, rows = DISPLAY[exp["kind"]](numeric, labels)
        blocks.append(w.table(exp["name"], exp["title"], cols, rows, numeric))
        if exp["kind"] == "rms" and exp.get("section") != "beyond":  # beyond draws its own
            fig = F.fig_rms_bars(numeric, labels, exp["title"])
            blocks.append(w.figure(f"{exp['name']}_rms", fig, f"{exp['title']}: mean, 95% CI"))
        if exp["kind"] == "run_time":
            fig = F.fig_run_time(numeric, labels, exp["title"])
            blocks.append(w.figure(f"{exp['name']}_time", fig, exp["title"]))
    blocks += special_figures(res, exp, w)
    return blocks


def _traced(res: T.Results, exp: dict[str, Any], **labels: Any) -> list[tuple[str, Any]]:
    out = []
    for cell in exp["cells"]:
        if all(cell["labels"].get(k) == v for k, v in labels.items()):
            out.append((cell["label"], res.trace(cell)))
    return out


def special_figures(res: T.Results, exp: dict[str, Any], w: Writer) -> list[dict[str, Any]]:
    """The paper's Figures 4-8 (seed 0 of each cell), and the compute-time distributions."""
    name, blocks = exp["name"], []
    cases = sorted({c["labels"]["case"] for c in exp["cells"] if "case" in c["labels"]})
    seed0 = f"seed {exp['cells'][0]['seeds'][0]}" if exp["cells"] else ""
    if name == "fig4":
        for cell in exp["cells"]:
            c = cell["labels"]["case"]
            fig = F.fig_tracking(res.trace(cell), f"Figure 4: noise case {c}, {seed0}")
            blocks.append(w.figure(f"fig4_case{c}", fig, f"Figure 4, case {c}"))
    elif name == "fig5":
        panels = [(f"T = {c['labels']['T']} s", [("EnKF-TDE", res.trace(c))]) for c in exp["cells"]]
        fig = F.fig_3d_panels(panels, f"Figure 5: sampling time, case 1, {seed0}")
        blocks.append(w.figure("fig5_sampling", fig, "Figure 5: 3D tracking per T"))
    elif name == "table3":
        panels = [(f"case {c}", _traced(res, exp, case=c)) for c in cases]
        fig = F.fig_3d_panels(panels, f"Figure 6: ensemble size N, {seed0}")
        blocks.append(w.figure("fig6_ensemble", fig, "Figure 6: 3D tracking per N and case"))
    elif name == "table5":
        cols = [(f"case {c}", _traced(res, exp, case=c)) for c in cases]
        fig = F.fig_errors(cols, f"Figure 7: tracking errors, {seed0}")
        blocks.append(w.figure("fig7_errors", fig, "Figure 7: tracking error vs time"))
        fig = F.fig_3d_panels(cols, f"Figure 7: 3D tracking, {seed0}")
        blocks.append(w.figure("fig7_3d", fig, "Figure 7: 3D tracking per controller"))
    elif name == "table7":
        panels = [(f"case {c}", _traced(res, exp, case=c)) for c in cases]
        fig = F.fig_3d_panels(panels, f"Figure 8: MPC vs EnKF-TDE, {seed0}")
        blocks.append(w.figure("fig8_mpc", fig, "Figure 8: 3D tracking, MPC vs EnKF-TDE"))
    if name == "table8" and (w.out / "bench.md").is_file():
        blocks.append(
            para(
                "The benchmark (`make bench`, every controller in one process, see bench.json; "
                "run separately, possibly on other code) measured:"
            )
        )
        blocks.append({"kind": "pre", "text": (w.out / "bench.md").read_text()})
    if name == "table8" and cases:
        lines = TM.step_time_lines(res, exp, cases[0])
        if any(len(p) for _, p in lines):
            title = f"Per-step compute time distribution (timing pass), case {cases[0]}"
            fig = F.fig_step_time(lines, title)
            blocks.append(w.figure("table8_distribution", fig, title))
    return blocks


# --- summary, claims, findings --------------------------------------------------------------------


def _pct_range(values: pd.Series) -> str:
    v = values.astype(float)
    v = v[np.isfinite(v)]
    return "-" if v.empty else f"{v.min():.1f}% to {v.max():.1f}%"


def claims_blocks(res: T.Results, w: Writer) -> list[dict[str, Any]]:
    claims = T.paper_claims().set_index("claim")
    blocks: list[dict[str, Any]] = []
    tdc = T.claim_tdc(res)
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
    mpc = TM.claim_mpc(res)
    if not mpc.empty and mpc["step_mean"].astype(float).isna().all():
        c = claims.loc["time_vs_mpc"]
        blocks.append(
            para(
                f"Claim: \u201c{c['text']}\u201d ({c['source']}). Not checked: no cell of it "
                "has a compute time from the timing pass. " + TM.method_text(res)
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
                f"The paper's own Table 8 gives {_pct_range(mpc['paper_table'])}."
            )
        )
        blocks.append(para(TM.method_text(res)))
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


def _cell_means(res: T.Results, exp_name: str, col: str, **labels: Any) -> dict[str, float]:
    """Mean of `col` (per axis) over the ok runs of the first cell matching labels."""
    exp = res.experiment(exp_name)
    if exp is None:
        return {}
    for cell in exp["cells"]:
        if all(cell["labels"].get(k) == v for k, v in labels.items()):
            ok = T._ok(res.cell_runs(cell))
            if ok.empty:
                return {}
            return {a: float(ok[f"{col}_{a}"].mean()) for a in T.AXES}
    return {}


def _xyz(d: dict[str, float]) -> str:
    return "(" + ", ".join(fmt(d[a], 3) for a in T.AXES) + ") m"


def findings(res: T.Results) -> list[str]:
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
    free = _cell_means(res, "reading_noise_free", "rms_whole", controller="TDC")
    p_enkf = {a: T.paper_value(paper, T_paper("table5", "enkf_tde", 1, 100), a) for a in T.AXES}
    if free and all(np.isfinite(list(p_enkf.values()))):
        out.append(
            f"Without any noise, TDC's whole-run RMS (x, y, z) is {_xyz(free)}: the deterministic "
            f"start-up transient alone. The paper's EnKF-TDE (case 1) reports {_xyz(p_enkf)}, "
            f"i.e. {fmt(p_enkf['y'] / free['y'], 3)}x the transient in y and "
            f"{fmt(p_enkf['z'] / free['z'], 3)}x in z. A noisy run cannot have less error than "
            "the noise-free transient unless the RMS window excludes it."
        )
    ours = _cell_means(res, "table5", "rms_whole", controller="EnKF-TDE (N=100)", case=1)
    ours_ss = _cell_means(res, "table5", "rms_steady", controller="EnKF-TDE (N=100)", case=1)
    if ours and ours_ss:
        out.append(
            f"Our EnKF-TDE (realizable tde forecast), case 1: whole-run {_xyz(ours)}, steady "
            f"{_xyz(ours_ss)} against the paper's {_xyz(p_enkf)}."
        )
    orc = _cell_means(res, "reading_forecast", "rms_whole", forecast="oracle (true v)", case=1)
    if orc:
        out.append(
            f"With eq. (41) read literally (the forecast uses the simulator's true velocity, "
            f"which no real filter has), case 1 whole-run RMS becomes {_xyz(orc)}."
        )
    lin = _cell_means(res, "table5", "rms_whole", controller="Linear (PD)", case=1)
    p_lin = {a: T.paper_value(paper, T_paper("table5", "linear", 1), a) for a in ("x", "y")}
    if lin and all(np.isfinite(list(p_lin.values()))):
        out.append(
            f"The linear controller read as a plain PD in force units gives whole-run x "
            f"{fmt(lin['x'], 3)} m, y {fmt(lin['y'], 3)} m in case 1 against the paper's "
            f"{fmt(p_lin['x'], 3)} / {fmt(p_lin['y'], 3)} m."
        )
    for exp_name, label_key, label in (
        ("reading_tdc", "reading", "eq. (15) literal"),
        ("reading_forecast", "forecast", "printed eq. (45)"),
    ):
        exp = res.experiment(exp_name)
        if exp is None:
            continue
        cells = [c for c in exp["cells"] if c["labels"].get(label_key) == label]
        runs = pd.concat([res.cell_runs(c) for c in cells]) if cells else pd.DataFrame()
        if len(runs):
            div = runs[runs["status"] == "diverged"]
            times = div["fail_time"].astype(float)
            when = f" at t = {times.min():.3g}-{times.max():.3g} s" if len(times) else ""
            out.append(f"{label}: {len(div)} of {len(runs)} runs diverged{when}.")
    return out


def T_paper(table: str, controller: str, case: int, n: int | None = None) -> dict[str, Any]:
    return {"table": table, "controller": controller, "noise_case": case, "ensemble_N": n}


def summary_blocks(res: T.Results, w: Writer) -> list[dict[str, Any]]:
    blocks: list[dict[str, Any]] = [
        para(
            f"A paper value counts as reproduced when ours/paper is within {T.AGREE_LOW:g}-"
            f"{T.AGREE_HIGH:g} (marked {CHECK.strip()} in the tables); the 95% CIs show whether "
            "a difference could be seed luck. "
            "Counts are over the (noise case, axis) values the paper gives."
        )
    ]
    rows_all = []
    for exp in res.experiments():
        if exp["kind"] != "rms" or not exp["cells"] or not exp.get("verdict", True):
            continue
        table = build_table(res, exp)
        group = label_columns(exp)[0]
        v = T.verdicts(table, group)
        for _, r in v.iterrows():
            rows_all.append([exp["name"], fmt(r[group])] + [fmt(x) for x in r.iloc[1:]])
    if rows_all:
        cols = ["experiment", "rows", "paper values", "whole reproduces", "whole ours/paper"]
        cols += ["steady reproduces", "steady ours/paper", "no value (failed/diverged)"]
        blocks.append(w.table("verdicts", "What reproduces", cols, rows_all, None))
    blocks.append({"kind": "list", "items": findings(res)})
    return blocks


def failure_blocks(res: T.Results, w: Writer) -> list[dict[str, Any]]:
    fails = T.failures(res)
    blocks: list[dict[str, Any]] = []
    unav = T.unavailable_cells(res)
    if unav:
        blocks.append(
            {"kind": "list", "items": [f"{e}: {lbl} unavailable: {why}" for e, lbl, why in unav]}
        )
    if fails.empty:
        blocks.append(para("Every run finished ok."))
        return blocks
    counts = fails.groupby(["controller", "status"]).size().reset_index(name="runs")
    blocks.append(para(f"{len(fails)} runs did not finish ok; they are excluded from every mean."))
    cols, rows = frame_display(counts)
    blocks.append(w.table("failure_counts", "Failures by controller", cols, rows, counts))
    cols, rows = frame_display(fails)
    blocks.append(w.table("failures", "Every failed or diverged run", cols, rows, fails))
    return blocks


def metadata_blocks(res: T.Results, w: Writer) -> list[dict[str, Any]]:
    m = res.manifest
    p, s = m.get("provenance", {}), m.get("settings", {})
    dirty = {True: "yes (uncommitted changes)", False: "no", None: "unknown"}[p.get("dirty")]
    items = [
        f"git commit: {p.get('commit')}; dirty: {dirty}",
        "code version (hash of the simulation code, part of every run id): "
        f"{s.get('code_version')}",
        f"Python {p.get('python')} ({p.get('implementation')}), {p.get('platform')}",
        f"CPU: {p.get('cpu')}, {p.get('cores')} cores; load average (1, 5, 15 min) when the "
        f"runs finished: {p.get('load_average')}",
        "packages: " + ", ".join(f"{k} {v}" for k, v in p.get("packages", {}).items()),
        f"date: {p.get('date')}",
        f"seeds: 0..{int(s.get('seeds', 1)) - 1} ({s.get('seeds')} per cell); "
        f"quick: {s.get('quick')}",
        f"runs: {s.get('runs')} unique ({s.get('reused')} reused from the cache); executor "
        f"{s.get('executor')}, jobs {s.get('jobs')} (accuracy runs only: their own step times "
        "are contended and never shown as compute times)",
        f"wall time of the accuracy runs: {fmt(s.get('wall_s'), 4)} s",
        TM.method_text(res),
        f"per-step time budget: {s.get('step_budget_ms') or 'none'} ms",
    ]
    if s.get("only"):
        items.append(f"experiments restricted with --only {s['only']}")
    blocks: list[dict[str, Any]] = [{"kind": "list", "items": items}]
    sc = pd.DataFrame(m.get("scenarios", []))
    if not sc.empty:
        cols, rows = frame_display(sc)
        blocks.append(
            w.table("scenarios", "Scenarios (digest = hash of every field)", cols, rows, sc)
        )
    ctrl = m.get("controllers", [])
    if ctrl:
        rows = [
            [
                c["label"],
                c["name"],
                c["source"],
                ", ".join(f"{k}={v}" for k, v in sorted(c["options_in_force"].items())),
                c.get("unavailable", ""),
            ]
            for c in ctrl
        ]
        cols = ["label", "controller", "source", "options in force", "unavailable"]
        blocks.append(w.table("controllers", "Controllers and options in force", cols, rows, None))
    return blocks


def assumption_blocks(res: T.Results, w: Writer) -> list[dict[str, Any]]:
    rows = [
        [a["topic"], a["choice"], a["alternatives"]] for a in res.manifest.get("assumptions", [])
    ]
    cols = ["topic", "choice in force", "alternatives shown"]
    return [w.table("assumptions", "Model and assumptions", cols, rows, None)]


def beyond_blocks(res: T.Results, w: Writer) -> tuple[str, list[dict[str, Any]]]:
    title = "Beyond the paper"
    blocks: list[dict[str, Any]] = []
    for exp in res.experiments("beyond"):
        blocks.append({"kind": "heading", "text": exp["title"], "id": exp["name"]})
        blocks += experiment_blocks(res, exp, w)
    sec = beyond_section.section(res)
    title = str(sec.get("title", title))
    blocks += [para(str(p)) for p in sec.get("paragraphs", [])]
    for t in sec.get("tables", []):
        cols, rows = frame_display(t["frame"])
        blocks.append(
            w.table(f"beyond_{t['name']}", t["title"], cols, rows, t["frame"], t.get("note", ""))
        )
    for f in sec.get("figures", []):
        blocks.append(w.figure(f"beyond_{f['name']}", f["figure"], f["title"]))
    return title, blocks


def render_report(out_dir: str | Path) -> Path:
    """Every table, figure and index.html from out_dir/data. Returns the index path."""
    out = Path(out_dir)
    res = T.Results.load(out)
    w = Writer(out)
    sections = [
        {
            "id": "summary",
            "title": "What reproduces and what does not",
            "blocks": summary_blocks(res, w),
        },
        {
            "id": "claims",
            "title": "The paper's headline claims, recomputed",
            "blocks": claims_blocks(res, w),
        },
    ]
    paper_blocks: list[dict[str, Any]] = []
    for exp in res.experiments("paper"):
        paper_blocks.append(
            {"kind": "heading", "text": f"{exp['paper_ref']}: {exp['title']}", "id": exp["name"]}
        )
        paper_blocks += experiment_blocks(res, exp, w)
    sections.append(
        {"id": "tables", "title": "The paper's tables and figures", "blocks": paper_blocks}
    )
    reading: list[dict[str, Any]] = [
        para(
            "Each reading the paper leaves open, the option used for the tables above (first row "
            "of each table) and what the numbers become under the alternatives."
        )
    ]
    for exp in res.experiments("reading"):
        reading.append({"kind": "heading", "text": exp["title"], "id": exp["name"]})
        reading += experiment_blocks(res, exp, w)
    sections.append({"id": "reproducing", "title": "Reproducing the paper", "blocks": reading})
    if res.experiments("beyond"):
        title, blocks = beyond_blocks(res, w)
        sections.append({"id": "beyond", "title": title, "blocks": blocks})
    sections.append({"id": "failures", "title": "Failures", "blocks": failure_blocks(res, w)})
    sections.append(
        {"id": "assumptions", "title": "Model and assumptions", "blocks": assumption_blocks(res, w)}
    )
    sections.append({"id": "metadata", "title": "Provenance", "blocks": metadata_blocks(res, w)})

    env = Environment(
        loader=FileSystemLoader(TEMPLATES), autoescape=True, undefined=StrictUndefined
    )
    html = env.get_template("index.html").render(
        title="auv-workbench: Liu & Li (2021) reproduced",
        sections=sections,
        settings=res.manifest.get("settings", {}),
        provenance=res.manifest.get("provenance", {}),
    )
    path = out / "index.html"
    atomic_write_text(path, html)
    _remove_stale(out, w)
    return path


def _remove_stale(out: Path, w: Writer) -> None:
    """Drop figures and tables an earlier render wrote that this one does not reference."""
    for path in (out / "figures").glob("*.svg"):
        if path.stem not in w.figures:
            path.unlink(missing_ok=True)
    for path in [*(out / "tables").glob("*.csv"), *(out / "tables").glob("*.md")]:
        if path.stem not in w.tables:
            path.unlink(missing_ok=True)
