"""The report's "Beyond the paper" section: pure functions of the metric rows of the grids that
`workbench.study.beyond` defines (a DataFrame in, tables, figures and sentences out), so every
number and sentence is computed from the runs, never typed in.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pandas as pd

from workbench.sim.noise import PAPER_CASES
from workbench.study.beyond import (
    AXES,
    ENKF,
    KF,
    LINEAR,
    LOW_Q,
    MPC,
    RATIO_TICKS,
    TDC_CLASSIC,
    TDE_BASED,
)


def add_3d(frame: pd.DataFrame) -> pd.DataFrame:
    """Adds rms_{whole,steady}_3d = RMS of the Euclidean position error (sqrt of the sum of the
    per-axis mean squares), one number per run for figures and sentences."""
    out = frame.copy()
    for kind in ("whole", "steady"):
        cols = [f"rms_{kind}_{a}" for a in AXES]
        out[f"rms_{kind}_3d"] = np.sqrt((out[cols].astype(float) ** 2).sum(axis=1, min_count=3))
    return out


def rows_of(results: Any, experiment: str) -> pd.DataFrame:
    """Tidy rows of one experiment from a `workbench.tables.Results`: the cell's labels as
    columns, one row per run (status included; unavailable cells have no rows)."""
    exp = results.experiment(experiment)
    if exp is None:
        return pd.DataFrame()
    parts = []
    for cell in exp["cells"]:
        runs = results.cell_runs(cell)
        if not len(runs):
            continue
        runs = runs.reset_index(drop=True).copy()
        for key, value in cell["labels"].items():
            runs[key] = value
        if "steady_start" in cell:
            runs["steady_start"] = cell["steady_start"]
        parts.append(runs)
    if not parts:
        return pd.DataFrame()
    return add_3d(pd.concat(parts, ignore_index=True))


def summarize(rows: pd.DataFrame, by: list[str], metric: str = "rms_steady_3d") -> pd.DataFrame:
    """Mean, 95% interval (`log_t_interval`: an RMS cannot go below zero) and run counts of
    `metric` per group; failed or diverged runs are counted, never averaged."""
    from workbench.report.intervals import log_t_interval

    out = []
    for key, g in rows.groupby(by, sort=False):
        key = key if isinstance(key, tuple) else (key,)
        ok = g[g["status"] == "ok"]
        mean, lo, hi = log_t_interval(ok[metric]) if len(ok) else (math.nan,) * 3
        out.append(
            {
                **dict(zip(by, key, strict=True)),
                "mean": mean,
                "lo": lo,
                "hi": hi,
                "ok": len(ok),
                "runs": len(g),
            }
        )
    return pd.DataFrame(out)


def paired_ratio(
    rows: pd.DataFrame, a: dict[str, Any], b: dict[str, Any], metric: str = "rms_steady_3d"
) -> tuple[float, float, float, int]:
    """Mean over seeds of metric(a) / metric(b), with its 95% t-interval and the number of
    pairs: the seeds where both runs are ok (common random numbers make them pairs, so the
    noise realisation both share cancels). NaN and 0 pairs if there are none."""
    from workbench.report.tables import t_interval

    def pick(sel: dict[str, Any]) -> pd.Series:
        m = rows["status"] == "ok"
        for k, v in sel.items():
            m &= rows[k] == v
        values = rows.loc[m].set_index("seed")[metric].astype(float)
        return values.groupby(level=0).first()  # a run shared by two cells counts once

    x, y = pick(a), pick(b)
    seeds = sorted(set(x.index) & set(y.index))
    if not seeds:
        return math.nan, math.nan, math.nan, 0
    mean, lo, hi = t_interval(x.loc[seeds].to_numpy() / y.loc[seeds].to_numpy())
    return mean, lo, hi, len(seeds)


def ratio_to_nominal(rows: pd.DataFrame, metric: str = "rms_steady_3d") -> pd.DataFrame:
    """Per controller, parameter and scale: paired ratio to the same controller at x1."""
    out = []
    for (ctrl, param), g in rows.groupby(["controller", "parameter"], sort=False):
        for s in sorted(set(g["scale"])):
            r, lo, hi, n = paired_ratio(g, {"scale": s}, {"scale": 1.0}, metric)
            out.append(
                {
                    "controller": ctrl,
                    "parameter": param,
                    "scale": s,
                    "mean": r,
                    "lo": lo,
                    "hi": hi,
                    "pairs": n,
                }
            )
    return pd.DataFrame(out)


def sensitivity(rows: pd.DataFrame, metric: str = "rms_steady_3d") -> pd.DataFrame:
    """Per controller and parameter: the worst ratio RMS(scale) / RMS(nominal) over the sweep
    (paired per seed), and at which scale."""
    out = []
    if rows.empty:
        return pd.DataFrame()
    for (ctrl, param), g in rows.groupby(["controller", "parameter"], sort=False):
        worst = (math.nan, math.nan, math.nan, 0)
        at = math.nan
        for s in sorted(set(g["scale"]) - {1.0}):
            r = paired_ratio(g, {"scale": s}, {"scale": 1.0}, metric)
            if np.isfinite(r[0]) and not (abs(r[0] - 1) <= abs(worst[0] - 1)):
                worst, at = r, s
        out.append(
            {
                "controller": ctrl,
                "parameter": param,
                "worst_ratio": worst[0],
                "lo": worst[1],
                "hi": worst[2],
                "at_scale": at,
                "pairs": worst[3],
            }
        )
    return pd.DataFrame(out)


def kf_vs_enkf(rows: pd.DataFrame, group: list[str], metric: str = "rms_steady_3d") -> pd.DataFrame:
    """Per scenario group: EnKF-TDE / KF-TDE (paired), and whether 1 is inside the interval."""
    out = []
    for key, g in rows.groupby(group, sort=False):
        key = key if isinstance(key, tuple) else (key,)
        r, lo, hi, n = paired_ratio(g, {"controller": ENKF}, {"controller": KF}, metric)
        if n:
            inside = bool(lo <= 1.0 <= hi) if np.isfinite(lo) else None
            out.append(
                {
                    **dict(zip(group, key, strict=True)),
                    "ratio": r,
                    "lo": lo,
                    "hi": hi,
                    "pairs": n,
                    "one_inside": inside,
                }
            )
    return pd.DataFrame(out)


# --- the report section ---------------------------------------------------------------------------


def _mean(rows: pd.DataFrame, metric: str = "rms_steady_3d", **sel: Any) -> float:
    """Mean of `metric` over the ok runs matching every label in `sel` (NaN if none)."""
    m = rows["status"] == "ok"
    for k, v in sel.items():
        m &= rows[k] == v
    vals = rows.loc[m, metric].astype(float)
    return float(vals.mean()) if len(vals) else math.nan


def _pct(ratio: float) -> str:
    """A ratio as a signed percentage change ('+12%', '-3.4%')."""
    change = (ratio - 1) * 100
    return f"{change:+.2g}%" if abs(change) < 10 else f"{change:+.0f}%"


def _x(ratio: float) -> str:
    return f"x{ratio:.3g}"


def _ci_text(lo: float, hi: float) -> str:
    """' [lo, hi]' (95% interval of the per-seed ratio), '' when there is none."""
    return f" [95% interval {lo:.3g}, {hi:.3g}]" if np.isfinite(lo) and np.isfinite(hi) else ""


def _versus(lo: float, hi: float) -> str:
    """How a paired ratio's interval places it against 1."""
    if not (np.isfinite(lo) and np.isfinite(hi)):
        return "(too few seeds for an interval)"
    if hi < 1.0:
        return "lower, beyond the seed-to-seed spread"
    if lo > 1.0:
        return "higher, beyond the seed-to-seed spread"
    return "not distinguishable from 1 with these seeds"


def _span_text(values: pd.Series, scale: float = 1.0, unit: str = "") -> str:
    lo, hi = float(values.min()) * scale, float(values.max()) * scale
    return f"{lo:.3g}{unit}" if f"{lo:.3g}" == f"{hi:.3g}" else f"{lo:.3g}-{hi:.3g}{unit}"


def _setup_text(rows: pd.DataFrame) -> str:
    """'noise case 1, 20 seeds, steady state t >= 20 s' from the rows themselves."""
    keys = [c for c in ("parameter", "scale", "disturbance", "noise", "controller") if c in rows]
    seeds = int(rows.groupby(keys)["seed"].nunique().max()) if len(rows) else 0
    text = f"{seeds} seed{'s' if seeds != 1 else ''}"
    if "steady_start" in rows and rows["steady_start"].notna().any():
        text += f", steady state t >= {_span_text(rows['steady_start'].astype(float))} s"
    ok = rows[rows["status"] == "ok"] if "status" in rows else rows
    if "duration" in ok and ok["duration"].notna().any():
        text += f" of {_span_text(ok['duration'].astype(float))}-s runs"
    return text


def sweep_table(rows: pd.DataFrame, parameter: str) -> pd.DataFrame:
    """Controllers x scales of one parameter: mean 3-D steady RMS (m), and the worst ratio."""
    sub = rows[rows["parameter"] == parameter]
    if sub.empty:
        return pd.DataFrame()
    s = summarize(sub, ["controller", "scale"])
    table = s.pivot(index="controller", columns="scale", values="mean")
    table = table.reindex([c for c in dict.fromkeys(sub["controller"]) if c in table.index])
    table.columns = [f"x{c:g}" for c in table.columns]
    sens = sensitivity(sub).set_index("controller")
    table["worst ratio to x1"] = sens["worst_ratio"]
    table["at"] = sens["at_scale"].map(lambda v: f"x{v:g}" if np.isfinite(v) else "-")
    return table.reset_index()


def disturbance_table(rows: pd.DataFrame, noise: str) -> pd.DataFrame:
    """Controllers x disturbances: mean 3-D steady RMS (m); effort and saturation beside."""
    sub = rows[rows["noise"] == noise]
    if sub.empty:
        return pd.DataFrame()
    order = list(dict.fromkeys(sub["controller"]))
    rms = summarize(sub, ["controller", "disturbance"]).pivot(
        index="controller", columns="disturbance", values="mean"
    )
    rms = rms[list(dict.fromkeys(sub["disturbance"]))].reindex(order)
    rms.columns = [f"RMS 3-D, {c} (m)" for c in rms.columns]
    ok = sub[sub["status"] == "ok"]
    none = ok[ok["disturbance"] == "none"].groupby("controller")["effort"].mean()
    sat_name = next((d for d in sub["disturbance"].unique() if d.startswith("saturation")), None)
    rms["effort, none (N)"] = none.reindex(order)
    if sat_name is not None:
        frac = ok[ok["disturbance"] == sat_name].groupby("controller")["saturation"].mean()
        rms[f"steps saturated, {sat_name}"] = frac.reindex(order)
    return rms.reset_index()


def fig_sweep(rows: pd.DataFrame, title: str):
    """RMS vs mismatch, one column per parameter, a line per controller. Top: mean 3-D steady
    RMS with the 95% interval of the mean; bottom: the paired ratio to the same controller at
    x1 (mean over seeds), where the noise realisation the runs share cancels."""
    import matplotlib.ticker  # noqa: PLC0415 - only the report needs matplotlib

    from workbench.report.figures import new_figure

    params = list(dict.fromkeys(rows["parameter"]))
    fig = new_figure(
        4.0 * len(params),
        6.4,
        left=0.07,
        right=0.99,
        bottom=0.17,
        top=0.92,
        wspace=0.3,
        hspace=0.35,
    )
    ratios = ratio_to_nominal(rows)
    for i, p in enumerate(params):
        sub = rows[rows["parameter"] == p]
        panels = (
            (summarize(sub, ["controller", "scale"]), "3-D RMS, steady state (m)"),
            (ratios[ratios["parameter"] == p], "ratio to x1 (same seeds)"),
        )
        for row, (s, ylabel) in enumerate(panels):
            ax = fig.add_subplot(2, len(params), row * len(params) + i + 1)
            for ctrl, g in s.groupby("controller", sort=False):
                g = g.sort_values("scale")
                mean = g["mean"].to_numpy(float)
                err = np.vstack(
                    [
                        np.nan_to_num(mean - g["lo"].to_numpy(float)),
                        np.nan_to_num(g["hi"].to_numpy(float) - mean),
                    ]
                )
                ax.errorbar(
                    g["scale"], mean, yerr=err, marker="o", ms=3, lw=1, capsize=2, label=ctrl
                )
            scales = sorted(s["scale"].unique())
            ax.set_xscale("log", base=2)
            ax.set_xticks(scales)
            ax.set_xticklabels([f"x{v:g}" for v in scales])
            ax.set_yscale("log")
            means = s["mean"].to_numpy(float)
            means = means[np.isfinite(means) & (means > 0)]
            if len(means) and row == 0:  # intervals below half the smallest mean run off
                ax.set_ylim(means.min() / 2, means.max() * 2)
            if row == 1:  # ratios: the whole interval in view, a tick at each "nice" ratio
                band = np.concatenate([means, s["lo"].to_numpy(float), s["hi"].to_numpy(float)])
                band = band[np.isfinite(band) & (band > 0)]
                low, high = min(band.min(initial=0.9), 0.9) / 1.05, max(band.max(initial=1.1), 1.1)
                ax.set_ylim(low, high * 1.05)
                ax.set_yticks([t for t in RATIO_TICKS if low <= t <= high * 1.05])
            if row == 0:
                ax.yaxis.set_major_locator(matplotlib.ticker.LogLocator(subs=(1.0, 2.0, 5.0)))
            ax.yaxis.set_major_formatter(matplotlib.ticker.FormatStrFormatter("%g"))
            ax.yaxis.set_minor_formatter(matplotlib.ticker.NullFormatter())
            ax.set_ylabel(ylabel)
            ax.grid(True, which="both", alpha=0.3)
            if row == 0:
                ax.set_title(p)
            else:
                ax.set_xlabel(f"plant {p} / nominal")
    handles, labels = fig.axes[0].get_legend_handles_labels() if fig.axes else ([], [])
    fig.legend(handles, labels, loc="lower center", ncol=4, fontsize=7)
    fig.suptitle(title)
    return fig


def steady_gain(q: np.ndarray, r: np.ndarray) -> np.ndarray:
    """Steady Kalman gain of a random-walk velocity model (v(k) = v(k-1) + w, z = v + n), which
    the vehicle nearly is over one step: P^- solves P^2 - Q P - Q R = 0, K = P^- / (P^- + R)."""
    q, r = np.asarray(q, float), np.asarray(r, float)
    p = (q + np.sqrt(q * q + 4.0 * q * r)) / 2.0
    return np.divide(p, p + r, out=np.ones_like(p), where=(p + r) > 0)


def _gain_text(q_factor: float) -> str:
    noise = PAPER_CASES[1]
    k = steady_gain(q_factor * noise.q_array, noise.r_array)
    return "/".join(f"{v:.2g}" for v in k)


def sanity_sentence(rows: pd.DataFrame) -> str | None:
    """The baseline check: classic EnKF vs EnKF-TDE (and the rest) with exact parameters."""
    nominal = rows[rows["scale"] == 1.0].drop_duplicates(["controller", "seed"])
    if nominal.empty:
        return None
    means = {c: _mean(nominal, controller=c) for c in dict.fromkeys(nominal["controller"])}
    listing = ", ".join(f"{c} {m:.3g} m" for c, m in means.items() if np.isfinite(m))
    text = (
        f"With exact parameters and no disturbance (noise case 1, {_setup_text(nominal)}), the "
        f"mean steady-state 3-D RMS error is: {listing}."
    )
    r, lo, hi, n = paired_ratio(nominal, {"controller": TDC_CLASSIC}, {"controller": ENKF})
    if n:
        text += f" TDC + classic EnKF / EnKF-TDE: {r:.3g}{_ci_text(lo, hi)}, {_versus(lo, hi)}"
        text += (
            "; on average the baseline is at least as good, as a sound baseline with the exact "
            "model should be."
            if r <= 1.0
            else "; the baseline is worse on average even with the exact model."
        )
    return text


def uncertainty_sentences(rows: pd.DataFrame) -> list[str]:
    """Worst RMS change per controller over the sweep, and what it says about the claim."""
    sens = sensitivity(rows)
    sens = sens[np.isfinite(sens["worst_ratio"].astype(float))] if len(sens) else sens
    if sens.empty:
        return []
    idx = sens.groupby("controller", sort=False)["worst_ratio"].apply(
        lambda s: (s - 1).abs().idxmax()
    )
    worst = sens.loc[idx]
    parts = [
        f"{r.controller} {_x(r.worst_ratio)} ({r.parameter} x{r.at_scale:g})"
        for r in worst.itertuples()
    ]
    out = [
        "Worst change of the steady-state 3-D RMS over plant added mass, drag and buoyancy "
        f"x{min(rows['scale']):g}..x{max(rows['scale']):g} (mean over seeds of the ratio to "
        "the same seed's exact-parameter run): " + "; ".join(parts) + "."
    ]
    classic = worst[worst["controller"] == TDC_CLASSIC]
    tde = worst[worst["controller"].isin(TDE_BASED)]
    if len(classic) and len(tde):
        c = classic.iloc[0]
        spread = float((tde["worst_ratio"] - 1).abs().max()) * 100
        small = abs(c.worst_ratio - 1) < 0.1 or (np.isfinite(c.lo) and c.lo <= 1.0 <= c.hi)
        if small:
            out.append(
                "At the paper's noise levels the classic EnKF is not noticeably hurt by the "
                f"mismatch: its worst change is {_pct(c.worst_ratio)} ({c.parameter} "
                f"x{c.at_scale:g}{_ci_text(c.lo, c.hi)}), the TDE-based controllers' at most "
                f"{spread:.2g}%. With case 1's Q and R its steady gain is about "
                f"{_gain_text(1.0)} (x/y/z, random-walk model): it follows the measurements "
                "within a few steps, so its model error barely enters."
            )
        else:
            out.append(
                f"The classic EnKF degrades under mismatch: worst {_pct(c.worst_ratio)} "
                f"({c.parameter} x{c.at_scale:g}{_ci_text(c.lo, c.hi)}), while the TDE-based "
                f"controllers change by at most {spread:.2g}%."
            )
    mpc = worst[worst["controller"] == MPC]
    if len(mpc) and abs(mpc.iloc[0].worst_ratio - 1) >= 0.1:
        m = mpc.iloc[0]
        out.append(
            f"The MPC, which predicts with the nominal linear model, is the most model-sensitive "
            f"here: {_pct(m.worst_ratio)} at {m.parameter} x{m.at_scale:g}"
            f"{_ci_text(m.lo, m.hi)}."
            if m.worst_ratio >= worst["worst_ratio"].max()
            else f"The MPC (nominal linear prediction model) changes by {_pct(m.worst_ratio)} at "
            f"{m.parameter} x{m.at_scale:g}{_ci_text(m.lo, m.hi)}."
        )
    return out


def trusting_sentences(rows: pd.DataFrame, paper_q_classic_change: float = math.nan) -> list[str]:
    """With Q x LOW_Q the classic forecast's bias shows; the TDE forecasts stay unbiased.

    `paper_q_classic_change` is the classic EnKF's worst |ratio - 1| at the paper's Q (from the
    uncertainty sweep), so the sentence can say whether the claim needs the small Q.
    """
    if rows.empty:
        return []
    out = []
    d = rows[rows["parameter"] == "drag"]
    two, one = {"scale": 2.0}, {"scale": 1.0}
    r, lo, hi, n = paired_ratio(
        d, {"controller": TDC_CLASSIC, **two}, {"controller": TDC_CLASSIC, **one}
    )
    ry = paired_ratio(
        d, {"controller": TDC_CLASSIC, **two}, {"controller": TDC_CLASSIC, **one}, "rms_steady_y"
    )[0]
    tde = [
        paired_ratio(d, {"controller": c, **two}, {"controller": c, **one})[0] for c in (ENKF, KF)
    ]
    tde = [t for t in tde if np.isfinite(t)]
    if n and tde:
        tde_change = max(abs(t - 1) for t in tde)
        text = (
            f"When every filter assumes Q x {LOW_Q:g} ({_setup_text(d)}; steady gain about "
            f"{_gain_text(LOW_Q)}), so that it trusts its forecast, twice the plant's drag "
            f"changes the classic EnKF's steady-state 3-D RMS by {_x(r)}{_ci_text(lo, hi)} "
            f"(sway axis {_x(ry)}), the EnKF-TDE's and KF-TDE's by "
            f"at most {tde_change * 100:.2g}%."
        )
        if np.isfinite(lo) and lo > 1.0 and tde_change < 0.1:
            text += (
                " A forecast through a wrong model is biased, a TDE forecast is not: the paper's "
                "claim holds in this form"
            )
            if np.isfinite(paper_q_classic_change) and paper_q_classic_change < 0.1:
                text += ", for a filter that trusts its model, and not at the paper's own Q"
            text += "."
        out.append(text)
    nominal = rows[rows["scale"] == 1.0].drop_duplicates(["controller", "seed"])
    r2, lo2, hi2, n2 = paired_ratio(nominal, {"controller": ENKF}, {"controller": KF})
    if n2:
        out.append(
            f"With exact parameters and the same Q x {LOW_Q:g}, EnKF-TDE / KF-TDE = {r2:.3g}"
            f"{_ci_text(lo2, hi2)}, {_versus(lo2, hi2)}. The EnKF's forecast mean carries "
            "sampling noise of variance Q/N per step, which a gain of about Q/(Q+R) corrects "
            "only slowly; the exact filter has none."
        )
    return out


def kf_sentence(frames: dict[str, pd.DataFrame]) -> str | None:
    """Where KF-TDE matches EnKF-TDE, over every noisy scenario of the beyond experiments."""
    parts = []
    for name, rows in frames.items():
        if rows.empty:
            continue
        sub = rows[rows["noise"] != "noise-free"] if "noise" in rows else rows
        group = [c for c in ("parameter", "scale", "disturbance") if c in sub]
        if len(sub):
            parts.append(kf_vs_enkf(sub, group).assign(experiment=name))
    t = pd.concat(parts, ignore_index=True) if parts else pd.DataFrame()
    if t.empty:
        return None
    match = int((t["one_inside"] == True).sum())  # noqa: E712 - object column
    text = (
        "KF-TDE vs EnKF-TDE (the same law; the exact constant Kalman gain Q/(Q+R) vs an "
        f"N = 100 ensemble), over {len(t)} noisy scenarios: EnKF-TDE / KF-TDE steady-state 3-D "
        f"RMS {_span_text(t['ratio'])}; 1 lies inside the 95% interval of the paired ratio in "
        f"{match} of {len(t)} (there they match within the seed-to-seed spread)."
    )
    for name, g in t.groupby("experiment", sort=False):
        text += f" {name}: median ratio {g['ratio'].median():.3g} over {len(g)} scenarios."
    return text


def disturbance_sentences(rows: pd.DataFrame) -> list[str]:
    """Currents and saturation, as ratios to the undisturbed runs, noisy and noise-free."""
    if rows.empty:
        return []
    out = []
    noisy = rows[rows["noise"] == "case 1"]
    for d in [d for d in dict.fromkeys(noisy["disturbance"]) if d != "none"]:
        parts = []
        for c in dict.fromkeys(noisy["controller"]):
            r = paired_ratio(
                noisy, {"controller": c, "disturbance": d}, {"controller": c, "disturbance": "none"}
            )[0]
            if np.isfinite(r):
                parts.append(f"{c} {_x(r)}")
        if parts:
            out.append(
                f"{d}, noise case 1 ({_setup_text(noisy)}): steady-state 3-D RMS relative to "
                "no disturbance: " + ", ".join(parts) + "."
            )
    free = rows[rows["noise"] == "noise-free"]
    for d in [d for d in dict.fromkeys(free["disturbance"]) if d.startswith("current")]:
        parts = []
        for c in dict.fromkeys(free["controller"]):
            a, b = (
                _mean(free, controller=c, disturbance="none"),
                _mean(free, controller=c, disturbance=d),
            )
            if np.isfinite(a) and np.isfinite(b):
                parts.append(f"{c} {a:.3g} -> {b:.3g} m")
        if parts:
            out.append(
                f"Noise-free, {d}: steady-state 3-D RMS without -> with it: "
                + ", ".join(parts)
                + "."
            )
    sat = [d for d in dict.fromkeys(noisy["disturbance"]) if d.startswith("saturation")]
    ok = noisy[noisy["status"] == "ok"]
    if sat and len(ok):
        effort = ok[ok["disturbance"] == "none"].groupby("controller", sort=False)["effort"].mean()
        frac = ok[ok["disturbance"] == sat[0]].groupby("controller", sort=False)["saturation"]
        frac = frac.mean()
        names = [c for c in TDE_BASED if c in effort.index and c in frac.index]
        if names and LINEAR in effort.index:
            out.append(
                "Why saturation hurts the TDE laws: without a limit they command an RMS force of "
                f"{_span_text(effort[names], unit=' N')} in noise case 1 (the linear PD "
                f"{effort[LINEAR]:.3g} N): the law's gain M_RB/T multiplies every change of the "
                f"velocity estimate. With {sat[0]} they are saturated on "
                f"{_span_text(frac[names], 100, '%')} of the steps. The paper reports no forces."
            )
    return out


def section(results: Any) -> dict[str, Any]:
    """The report's "Beyond the paper" section (interface: workbench.report.html)."""
    frames = {
        name: rows_of(results, name)
        for name in ("beyond_uncertainty", "beyond_trusting", "beyond_disturbance")
    }
    sweep, trusting, dist = (frames[k] for k in frames)
    paragraphs: list[str] = []
    tables: list[dict[str, Any]] = []
    figures: list[dict[str, Any]] = []
    if not sweep.empty:
        s = sanity_sentence(sweep)
        paragraphs += [s] if s else []
        paragraphs += uncertainty_sentences(sweep)
        for p in dict.fromkeys(sweep["parameter"]):
            tables.append(
                {
                    "name": f"uncertainty_{p.replace(' ', '_')}",
                    "title": f"Plant {p} x scale: mean steady-state 3-D RMS (m), noise case 1",
                    "frame": sweep_table(sweep, p),
                    "note": "Worst ratio: paired per seed against x1 (the largest change).",
                }
            )
        figures.append(
            {
                "name": "uncertainty",
                "figure": fig_sweep(sweep, "RMS vs hydrodynamic mismatch (noise case 1)"),
                "title": "Steady-state 3-D RMS vs plant/nominal parameter ratio: mean, 95% CI",
            }
        )
    if not trusting.empty:
        sens = sensitivity(sweep) if not sweep.empty else pd.DataFrame()
        classic = sens[sens["controller"] == TDC_CLASSIC] if len(sens) else sens
        change = float((classic["worst_ratio"] - 1).abs().max()) if len(classic) else math.nan
        paragraphs += trusting_sentences(trusting, change)
        for p in dict.fromkeys(trusting["parameter"]):
            tables.append(
                {
                    "name": f"trusting_{p.replace(' ', '_')}",
                    "title": f"Filters assume Q x {LOW_Q:g}; plant {p} x scale: "
                    "mean steady 3-D RMS (m)",
                    "frame": sweep_table(trusting, p),
                }
            )
        figures.append(
            {
                "name": "trusting",
                "figure": fig_sweep(trusting, f"Filters assuming Q x {LOW_Q:g}"),
                "title": f"Filters that trust their forecast (Q x {LOW_Q:g}): RMS vs mismatch",
            }
        )
    k = kf_sentence(frames)
    paragraphs += [k] if k else []
    if not dist.empty:
        paragraphs += disturbance_sentences(dist)
        for noise in dict.fromkeys(dist["noise"]):
            tables.append(
                {
                    "name": f"disturbance_{noise.replace(' ', '_')}",
                    "title": f"Disturbances ({noise}): mean steady-state 3-D RMS, effort, "
                    "saturation",
                    "frame": disturbance_table(dist, noise),
                    "note": "Effort: RMS of |tau| over the run without disturbance.",
                }
            )
    if not paragraphs:
        paragraphs.append("No runs of the beyond-the-paper experiments are in this report.")
    return {
        "title": "Beyond the paper",
        "paragraphs": paragraphs,
        "tables": tables,
        "figures": figures,
    }
