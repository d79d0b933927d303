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
    err = np.abs(_error(trace))
    t = np.asarray(trace.t, float)
    moves = _moves(trace)
    out = np.full(3, math.nan)
    if len(t) < 2 or not np.isfinite(moves).all() or moves.max() <= 0:
        return out
    for i in range(3):
        width = band * (moves[i] if moves[i] > 0 else moves.max())
        outside = np.flatnonzero(err[:, i] > width)
        if len(outside) == 0:
            out[i] = t[0]
        elif outside[-1] < len(t) - 1:
            out[i] = t[outside[-1] + 1]
    return out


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


def trace_metrics(trace: Trace) -> dict[str, float]:
    """The run-row columns of the metrics above, at the run's full control rate."""
    row: dict[str, float] = {}
    for name, fn in (("iae", iae), ("ise", ise), ("itae", itae), ("overshoot", overshoot)):
        for axis, value in zip("xyz", fn(trace).tolist(), strict=True):
            row[f"{name}_{axis}"] = float(value)
    for band in SETTLING_BANDS:
        values = settling_time(trace, band).tolist()
        for axis, value in zip("xyz", values, strict=True):
            row[f"{band_name(band)}_{axis}"] = float(value)
    row["energy_abs"] = energy_abs(trace)
    row["energy_sq"] = energy_sq(trace)
    row["chattering"] = chattering(trace)
    return row
