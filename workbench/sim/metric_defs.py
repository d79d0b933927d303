"""Metrics a researcher chooses, as pure functions of one run's `Trace` (numpy only).

Position error e(k) = eta_r(t_k) - eta(t_k) at the control instants. Integrals are the left
rectangle rule over the run's own time steps, sum over k < n of f(t_k) (t_{k+1} - t_k): the
command tau(k) is held over [t_k, t_k+1), so the sum is exact for it, and the same rule on the
error keeps every integral on one footing. Each function returns one value per axis (x, y, z)
or one number; a run shorter than two instants gives NaN.

    iae          integral of |e| dt                                 m s, per axis
    ise          integral of e^2 dt                                 m^2 s, per axis
    itae         integral of t |e| dt                               m s^2, per axis
    settling     the time after which |e| stays within the band     s, per axis
    overshoot    largest excursion past the reference's final value, in the direction of
                 the move, relative to the move                     share, per axis
    energy_abs   integral of |tau . v| dt (mechanical power, body frame; drag and thrust)  J
    energy_sq    integral of |tau|^2 dt (the quadratic cost of a command)                  N^2 s
    chattering   total variation of the command, sum over k of |tau(k+1) - tau(k)|, summed
                 over the axes (a smooth command scores low, a chattering one high)        N

The settling band is a share of the move on that axis (the largest |eta_r(t) - eta_r(0)|; a
step's height): `SETTLING_BANDS` are the bands a run row records (2 % is the default and the
textbook one). On an axis whose reference does not move, the band is that share of the largest
move of any axis; a run whose reference never moves has no settling time (NaN), nor does a run
still outside the band at its end.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:  # only a type
    from workbench.sim.trace import Trace

SETTLING_BANDS = (0.01, 0.02, 0.05, 0.10)  # shares of the move; a row records each
DEFAULT_SETTLING_BAND = 0.02


def band_name(band: float) -> str:
    """The metric name of a settling band: 'settling_time' (2 %) or 'settling_time_5pct'."""
    if band == DEFAULT_SETTLING_BAND:
        return "settling_time"
    return f"settling_time_{band * 100:g}pct"


def _error(trace: Trace) -> np.ndarray:
    return np.asarray(trace.eta_r, float) - np.asarray(trace.eta, float)


def _steps(trace: Trace) -> tuple[np.ndarray, np.ndarray]:
    """(t_k, dt_k) for k < n: the left end and width of each step of the run."""
    t = np.asarray(trace.t, float)
    return t[:-1], np.diff(t)


def _integral(values: np.ndarray, trace: Trace) -> np.ndarray:
    """Left-rectangle integral over the run of per-instant values (n+1, 3) -> (3,)."""
    _, dt = _steps(trace)
    if len(dt) == 0:
        return np.full(values.shape[1:], math.nan)
    return np.sum(values[: len(dt)] * dt[:, None], axis=0)


def iae(trace: Trace) -> np.ndarray:
    """Integral of the absolute position error per axis (m s)."""
    return _integral(np.abs(_error(trace)), trace)


def ise(trace: Trace) -> np.ndarray:
    """Integral of the squared position error per axis (m^2 s)."""
    return _integral(np.square(_error(trace)), trace)


def itae(trace: Trace) -> np.ndarray:
    """Integral of time x absolute position error per axis (m s^2): weighs late errors."""
    t = np.asarray(trace.t, float)
    return _integral(t[:, None] * np.abs(_error(trace)), trace)


def _moves(trace: Trace) -> np.ndarray:
    """Per axis, the largest |eta_r(t) - eta_r(0)| (a step's height)."""
    ref = np.asarray(trace.eta_r, float)
    if len(ref) == 0:
        return np.full(3, math.nan)
    return np.max(np.abs(ref - ref[0]), axis=0)


def settling_time(trace: Trace, band: float = DEFAULT_SETTLING_BAND) -> np.ndarray:
    """Per axis, the first instant from which |e| stays within `band` x the move to the end
    of the run (s); NaN if the reference never moves or the error ends outside the band."""
    return settling_times(trace, (band,))[0]


def overshoot(trace: Trace) -> np.ndarray:
    """Per axis, max(0, largest excursion of eta past the final reference value in the
    direction of the move) / the move (a share: 0.1 = 10 %); NaN on an axis that does not move.
    """
    ref = np.asarray(trace.eta_r, float)
    eta = np.asarray(trace.eta, float)
    out = np.full(3, math.nan)
    if len(ref) < 2:
        return out
    for i in range(3):
        move = ref[-1, i] - ref[0, i]
        if move == 0:
            continue
        past = (eta[:, i] - ref[-1, i]) * np.sign(move)
        out[i] = max(0.0, float(np.max(past))) / abs(move)
    return out


def energy_abs(trace: Trace) -> float:
    """Integral of |tau . nu| dt (J): the mechanical work of the thrust, whichever sign."""
    tau = np.asarray(trace.tau, float)
    nu = np.asarray(trace.nu, float)[: len(tau)]
    _, dt = _steps(trace)
    if len(dt) == 0 or len(tau) == 0:
        return math.nan
    power = np.abs(np.sum(tau * nu, axis=1))
    return float(np.sum(power[: len(dt)] * dt[: len(power)]))


def energy_sq(trace: Trace) -> float:
    """Integral of |tau|^2 dt (N^2 s): the quadratic cost of the command."""
    tau = np.asarray(trace.tau, float)
    _, dt = _steps(trace)
    if len(dt) == 0 or len(tau) == 0:
        return math.nan
    return float(np.sum(np.sum(tau**2, axis=1)[: len(dt)] * dt[: len(tau)]))


def chattering(trace: Trace) -> float:
    """Total variation of the command (N): sum over steps and axes of |tau(k+1) - tau(k)|."""
    tau = np.asarray(trace.tau, float)
    if len(tau) < 2:
        return math.nan
    return float(np.sum(np.abs(np.diff(tau, axis=0))))


def settling_times(trace: Trace, bands: tuple[float, ...]) -> np.ndarray:
    """`settling_time` of every band at once, (bands, axes): the running maximum of |e| from
    the end back, m(k) = max over j >= k of |e(j)|, falls below a band at the first instant from
    which |e| stays within it, so the count of instants with m(k) > band is that instant's
    index (the whole run: it ends outside the band, NaN)."""
    err = np.abs(_error(trace))
    t = np.asarray(trace.t, float)
    moves = _moves(trace)
    out = np.full((len(bands), 3), math.nan)
    if len(t) < 2 or not np.isfinite(moves).all() or moves.max() <= 0:
        return out
    rising = np.maximum.accumulate(err[::-1], axis=0)  # m(k) from the end: non-decreasing
    top = float(moves.max())
    shares = np.asarray(bands, float)
    n = len(t)
    for i in range(3):
        widths = shares * (float(moves[i]) if moves[i] > 0 else top)
        first = n - np.searchsorted(rising[:, i], widths, side="right")  # instants with m > w
        inside = first < n
        out[inside, i] = t[first[inside]]
    return out


def trace_metrics(trace: Trace) -> dict[str, float]:
    """The run-row columns of the metrics above, at the run's full control rate: `group_metrics`
    of a group of one, so a run computed alone and one computed in a batch agree bit for bit."""
    tau = np.asarray(trace.tau, float)
    nu = np.asarray(trace.nu, float)[: len(tau)]
    cols = group_metrics(
        np.asarray(trace.t, float),
        np.asarray(trace.eta_r, float),
        np.asarray(trace.eta, float)[:, :, None],
        nu[:, :, None],
        tau[:, :, None],
    )
    return {name: values[0] for name, values in cols.items()}


def _row_sums(values: np.ndarray) -> np.ndarray:
    """Sum over the steps (axis 0) of (step, ...) values, each series as one contiguous row
    (numpy's pairwise sum of a 1-D array): the same numbers for any number of seeds beside."""
    moved = np.moveaxis(values, 0, -1)
    return np.ascontiguousarray(moved).sum(axis=-1)


def group_metrics(
    t: np.ndarray, eta_r: np.ndarray, eta: np.ndarray, nu: np.ndarray, tau: np.ndarray
) -> dict[str, list[float]]:
    """The metrics above for S runs that share their time base and reference: eta (n+1, 3, S),
    nu and tau (n, 3, S); one value per run of each run-row column."""
    seeds = eta.shape[2]
    out: dict[str, list[float]] = {}
    err = eta_r[:, :, None] - eta
    dt = np.diff(t)
    k = min(len(dt), len(tau))
    nan = np.full((3, seeds), math.nan)
    if k:
        w = dt[:k, None, None]
        head = np.abs(err[:k])
        sums = {
            "iae": _row_sums(head * w),
            "ise": _row_sums(np.square(err[:k]) * w),
            "itae": _row_sums(t[:k, None, None] * head * w),
        }
    else:
        sums = {"iae": nan, "ise": nan, "itae": nan}
    sums["overshoot"] = _group_overshoot(eta_r, eta)
    for name, v in sums.items():
        for i, axis in enumerate("xyz"):
            out[f"{name}_{axis}"] = [float(x) for x in v[i]]
    settle = _group_settling(t, eta_r, np.abs(err), SETTLING_BANDS)  # (bands, 3, S)
    for b, band in enumerate(SETTLING_BANDS):
        for i, axis in enumerate("xyz"):
            out[f"{band_name(band)}_{axis}"] = [float(x) for x in settle[b, i]]
    if k:
        w2 = dt[:k, None]
        p = tau[:k] * nu[:k]
        power = np.abs((p[:, 0] + p[:, 1]) + p[:, 2])  # (step, seed)
        sq = tau[:k] ** 2
        energy_abs = _row_sums(power * w2)
        energy_sq = _row_sums(((sq[:, 0] + sq[:, 1]) + sq[:, 2]) * w2)
    else:
        energy_abs = energy_sq = np.full(seeds, math.nan)
    if len(tau) >= 2:
        per_axis = _row_sums(np.abs(np.diff(tau, axis=0)))  # (3, S)
        chatter = (per_axis[0] + per_axis[1]) + per_axis[2]
    else:
        chatter = np.full(seeds, math.nan)
    out["energy_abs"] = [float(x) for x in energy_abs]
    out["energy_sq"] = [float(x) for x in energy_sq]
    out["chattering"] = [float(x) for x in chatter]
    return out


def _group_overshoot(eta_r: np.ndarray, eta: np.ndarray) -> np.ndarray:
    out = np.full((3, eta.shape[2]), math.nan)
    if len(eta_r) < 2:
        return out
    for i in range(3):
        move = eta_r[-1, i] - eta_r[0, i]
        if move == 0:
            continue
        past = np.max((eta[:, i, :] - eta_r[-1, i]) * np.sign(move), axis=0)
        out[i] = np.maximum(past, 0.0) / abs(move)
    return out


def _group_settling(
    t: np.ndarray, eta_r: np.ndarray, abs_err: np.ndarray, bands: tuple[float, ...]
) -> np.ndarray:
    out = np.full((len(bands), 3, abs_err.shape[2]), math.nan)
    ref = eta_r
    if len(t) < 2 or len(ref) == 0:
        return out
    moves = np.max(np.abs(ref - ref[0]), axis=0)
    if not np.isfinite(moves).all() or moves.max() <= 0:
        return out
    tail = np.maximum.accumulate(abs_err[::-1], axis=0)  # m(k) from the end, per seed
    n = len(t)
    shares = np.asarray(bands, float)
    for i in range(3):
        widths = shares * (float(moves[i]) if moves[i] > 0 else float(moves.max()))
        first = np.sum(tail[:, i, :, None] > widths[None, None, :], axis=0)  # (S, bands)
        inside = first < n
        values = np.full(first.shape, math.nan)
        values[inside] = t[first[inside]]
        out[:, i, :] = values.T
    return out
