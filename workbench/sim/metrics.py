"""Metrics of one run: one flat dict (a row of the results table) per Trace.

Position error e(k) = eta_r(kT) - eta(kT) (true position), sampled at the control instants
k = 0..n (the start-up error at t = 0 included). RMS per axis over the whole run and over the
steady-state window t >= steady_start; the integrals, settling times, overshoot, energy and
chattering of `workbench.sim.metric_defs`. Compute time uses only the controller's decision steps
(every step, or every `decision_period` steps for an MPC that re-plans every Ts).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

import numpy as np

from workbench.sim.metric_defs import group_metrics, trace_metrics

if TYPE_CHECKING:  # only a type: `Trace.metrics()` imports this module
    from workbench.sim.trace import Trace

AXES = ("x", "y", "z")
# Extra starts of the RMS window (s), besides 0 (whole run) and the scenario's steady_start: the
# steady window is a choice the paper does not state, so the report shows how its verdict moves
# with the start (columns rms_from_<t>s_<axis>; NaN when the run is shorter).
WINDOW_STARTS = (10.0, 30.0, 40.0, 60.0)


def window_column(start: float, axis: str) -> str:
    """The runs-table column of the RMS over t >= start on one axis."""
    return f"rms_from_{start:g}s_{axis}"


def rms(values: np.ndarray) -> np.ndarray:
    """Root mean square along axis 0 (NaN for an empty window)."""
    if len(values) == 0:
        return np.full(values.shape[1:], np.nan)
    return np.sqrt(np.mean(np.square(values), axis=0))


def position_error(trace: Trace) -> np.ndarray:
    return trace.eta_r - trace.eta


def decision_compute_ns(trace: Trace) -> np.ndarray:
    """Per-step controller time at decision steps only."""
    return trace.compute_ns[:: max(1, trace.decision_period)]


def compute_stats(ns: np.ndarray) -> dict[str, float]:
    if len(ns) == 0:
        return {k: math.nan for k in ("mean", "median", "p95", "max")}
    us = ns / 1e3
    return {
        "mean": float(us.mean()),
        "median": float(np.median(us)),
        "p95": float(np.percentile(us, 95)),
        "max": float(us.max()),
    }


# what a metrics row says about the run rather than measures: `Trace.metadata()` holds these,
# `Trace.metrics()` the rest, so `{"controller": my_label, **trace.metrics()}` keeps my label
RUN_METADATA = (
    "scenario",
    "scenario_digest",
    "controller",
    "seed",
    "status",
    "reason",
    "fail_time",
    "used_oracle",
    "used_nominal_model",
    "batched",
)


def run_metrics(trace: Trace, saturation_limit: float | None = None) -> dict[str, Any]:
    """Everything the tables need from one run, as plain floats/strings."""
    err = position_error(trace)
    steady = trace.t >= trace.steady_start - 1e-9
    whole = rms(err)
    ss = rms(err[steady])
    row: dict[str, Any] = {
        "scenario": trace.scenario,
        "scenario_digest": trace.scenario_digest,
        "controller": trace.controller,
        "seed": trace.seed,
        "status": trace.status,
        "reason": trace.reason,
        "fail_time": trace.fail_time,
        "used_oracle": trace.used_oracle,
        "used_nominal_model": trace.used_nominal_model,
        "n_steps": trace.n_done,
        "duration": float(trace.t[-1]) if len(trace.t) else 0.0,
    }
    for i, axis in enumerate(AXES):
        row[f"rms_whole_{axis}"] = float(whole[i])
        row[f"rms_steady_{axis}"] = float(ss[i])
        row[f"max_err_{axis}"] = float(np.max(np.abs(err[:, i]))) if len(err) else math.nan
    for start in WINDOW_STARTS:
        tail = rms(err[trace.t >= start - 1e-9])
        for i, axis in enumerate(AXES):
            row[window_column(start, axis)] = float(tail[i])
    tau = trace.tau
    row["effort"] = float(np.sqrt(np.mean(np.sum(tau**2, axis=1)))) if len(tau) else math.nan
    limit = trace.tau_limit if saturation_limit is None else saturation_limit
    if math.isfinite(limit) and len(tau):
        row["saturation"] = float(np.mean(np.any(np.abs(tau) >= limit * (1 - 1e-9), axis=1)))
        row["max_abs_tau"] = float(np.max(np.abs(tau)))
    else:
        row["saturation"] = 0.0
        row["max_abs_tau"] = float(np.max(np.abs(tau))) if len(tau) else math.nan
    stats = compute_stats(decision_compute_ns(trace))
    for key, value in stats.items():
        row[f"step_us_{key}"] = value
    # a batched run has no per-step times (NaN above): its compute is not one controller's
    row["run_compute_s"] = math.nan if trace.batched else float(trace.compute_ns.sum() / 1e9)
    row["wall_s"] = trace.wall_s
    row["batched"] = trace.batched
    for key, value in trace.info.items():
        row[f"info_{key}"] = value
    row.update(trace_metrics(trace))  # after the core columns of the results database
    return row


def batch_metrics(traces: Sequence[Trace]) -> list[dict[str, Any]]:
    """`run_metrics` of each trace, bit for bit, with one numpy pass per group of traces that
    share their time base, reference and limits (the seeds of a batch that ran to the end)
    instead of one pass per trace. Any other trace goes through `run_metrics` itself.

    Bit for bit because every number is computed with the same operations in the same order:
    the logs are stacked step-major (step, axis, seed), as the batch keeps them, so a mean over
    the steps adds each seed's values one step after the other, as `run_metrics`' mean over
    axis 0 of a (step, axis) array does; the sum of the three squared forces is written out
    left to right, as numpy adds three contiguous values; and the mean of that sum over the
    steps runs over each seed's contiguous row, numpy's pairwise sum, as on one trace."""
    rows: list[dict[str, Any] | None] = [None] * len(traces)
    groups: dict[tuple, list[int]] = {}
    for i, tr in enumerate(traces):
        if len(tr.compute_ns) or not len(tr.tau) or not len(tr.t):
            rows[i] = run_metrics(tr)
            continue
        key = (len(tr.t), len(tr.tau), tr.steady_start, tr.tau_limit, tr.decision_period)
        members = groups.setdefault(key, [])
        if members and not _same_base(traces[members[0]], tr):
            rows[i] = run_metrics(tr)  # rare: another reference in the same batch
            continue
        members.append(i)
    for members in groups.values():
        group = [traces[i] for i in members]
        for i, row in zip(members, _group_metrics(group), strict=True):
            rows[i] = row
    return rows  # type: ignore[return-value]


def _same_base(a: Trace, b: Trace) -> bool:
    return _same_array(a.t, b.t) and _same_array(a.eta_r, b.eta_r)


def _same_array(a: np.ndarray, b: np.ndarray) -> bool:
    """Equal arrays; views of the same memory (a batch's seeds share these) are so at once."""
    same_view = a.shape == b.shape and a.strides == b.strides
    same_view = same_view and a.__array_interface__["data"] == b.__array_interface__["data"]
    return same_view or np.array_equal(a, b)


def _group_metrics(group: Sequence[Trace]) -> list[dict[str, Any]]:
    first = group[0]
    eta = np.stack([tr.eta for tr in group], axis=2)  # (step, axis, seed)
    err = first.eta_r[:, :, None] - eta
    squared = np.square(err)
    whole = np.sqrt(np.mean(squared, axis=0))  # (axis, seed)
    ss = _window_rms(squared, first.t, first.steady_start, whole.shape)
    tails = {w: _window_rms(squared, first.t, w, whole.shape) for w in WINDOW_STARTS}
    max_err = np.max(np.abs(err), axis=0)
    tau = np.stack([tr.tau for tr in group], axis=2)
    sq = tau**2
    per_step = (sq[:, 0] + sq[:, 1]) + sq[:, 2]  # (step, seed)
    effort = np.sqrt(np.mean(np.ascontiguousarray(per_step.T), axis=1))
    limit = first.tau_limit
    abs_tau = np.abs(tau)
    if math.isfinite(limit):
        saturation = np.mean(np.any(abs_tau >= limit * (1 - 1e-9), axis=1), axis=0)
    else:
        saturation = np.zeros(len(group))
    max_abs_tau = np.max(abs_tau, axis=(0, 1))
    nu = np.stack([tr.nu[: len(tr.tau)] for tr in group], axis=2)
    extra = group_metrics(first.t, first.eta_r, eta, nu, tau)
    per_seed = {}  # column -> one value per seed, as Python floats, in run_metrics' order
    for i, axis in enumerate(AXES):
        per_seed[f"rms_whole_{axis}"] = whole[i].tolist()
        per_seed[f"rms_steady_{axis}"] = ss[i].tolist()
        per_seed[f"max_err_{axis}"] = max_err[i].tolist()
    for w in WINDOW_STARTS:
        for i, axis in enumerate(AXES):
            per_seed[window_column(w, axis)] = tails[w][i].tolist()
    per_seed["effort"] = effort.tolist()
    per_seed["saturation"] = saturation.tolist()
    per_seed["max_abs_tau"] = max_abs_tau.tolist()
    order = list(per_seed)
    duration = float(first.t[-1])
    stats = {f"step_us_{k}": v for k, v in compute_stats(np.zeros(0)).items()}
    out = []
    for j, tr in enumerate(group):
        row: dict[str, Any] = {
            "scenario": tr.scenario,
            "scenario_digest": tr.scenario_digest,
            "controller": tr.controller,
            "seed": tr.seed,
            "status": tr.status,
            "reason": tr.reason,
            "fail_time": tr.fail_time,
            "used_oracle": tr.used_oracle,
            "used_nominal_model": tr.used_nominal_model,
            "n_steps": tr.n_done,
            "duration": duration,
        }
        for name in order:
            row[name] = per_seed[name][j]
        row.update(stats)
        row["run_compute_s"] = math.nan if tr.batched else float(tr.compute_ns.sum() / 1e9)
        row["wall_s"] = tr.wall_s
        row["batched"] = tr.batched
        for key, value in tr.info.items():
            row[f"info_{key}"] = value
        row.update({name: values[j] for name, values in extra.items()})
        out.append(row)
    return out


def _window_rms(
    squared: np.ndarray, t: np.ndarray, start_s: float, shape: tuple[int, ...]
) -> np.ndarray:
    """RMS over the steps t >= start_s of (step, axis, seed) squared errors, computed as
    `rms` computes it on one trace (NaN for an empty window)."""
    inside = t >= start_s - 1e-9
    first = int(np.argmax(inside))  # time only grows: the window is the steps from here on
    if not inside.any():
        return np.full(shape, np.nan)
    if inside[first:].all():
        return np.sqrt(np.mean(squared[first:], axis=0))
    return np.sqrt(np.mean(squared[inside], axis=0))
