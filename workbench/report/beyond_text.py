"""The sentences of the beyond-the-paper section, generated from the rows (never typed in)."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pandas as pd

from workbench.report.beyond_stats import (
    kf_vs_enkf,
    paired_ratio,
    sensitivity,
)
from workbench.sim.noise import PAPER_CASES
from workbench.study.beyond_grids import (
    ENKF,
    KF,
    LINEAR,
    LOW_Q,
    MPC,
    TDC_CLASSIC,
    TDE_BASED,
)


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
        f"x{min(rows['scale']):g}..x{max(rows['scale']):g} (geometric mean over seeds of the "
        "ratio to the same seed's exact-parameter run): " + "; ".join(parts) + "."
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
