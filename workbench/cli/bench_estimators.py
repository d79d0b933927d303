"""`bench --sections estimators`: the per-update time of each EnKF implementation, the exact
KF and filterpy's EnKF on the EnKF-TDE's own estimation problem (N = 100), and the per-call
statistics every bench section reports."""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from typing import Any

import numpy as np

from controllers.base import ControlContext


def step_stats(ns: np.ndarray) -> dict[str, float]:
    """Median, p95, max and mean of per-call times in ns, in microseconds."""
    us = np.asarray(ns, float) / 1e3
    return {
        "median_us": float(np.median(us)),
        "p95_us": float(np.percentile(us, 95)),
        "max_us": float(us.max()),
        "mean_us": float(us.mean()),
    }


def _estimation_problem(n: int, seed: int = 0):
    """The EnKF-TDE's estimation problem: known prediction u(k-1), noisy velocity z(k), case 1."""
    q, r = np.array([0.16, 0.04, 0.09]), np.array([0.64, 0.04, 1.0])
    data = np.random.default_rng(seed)
    prediction = np.cumsum(data.normal(0, 0.01, (n, 3)), axis=0)
    truth = prediction + data.normal(0, np.sqrt(q), (n, 3))
    z = truth + data.normal(0, np.sqrt(r), (n, 3))
    return q, r, prediction, z


def _ctx(q: np.ndarray, r: np.ndarray, seed: int) -> ControlContext:
    return ControlContext(
        T=0.01, m_rb=219.8, kp=np.zeros(3), kd=np.zeros(3), q=q, r=r,
        tau_max=np.full(3, math.inf), psi_c=0.0, n_steps=0, rng=np.random.default_rng(seed),
    )  # fmt: skip


def _time_calls(step: Callable[[int], Any], n: int) -> np.ndarray:
    times = np.zeros(n, dtype=np.int64)
    clock = time.perf_counter_ns
    for k in range(n):
        t0 = clock()
        step(k)
        times[k] = clock() - t0
    return times


def bench_estimators(n: int) -> list[dict[str, Any]]:
    """Per-update time of each EnKF implementation, the exact KF, and filterpy's EnKF (N = 100)."""
    from controllers.estimators import EnKFEstimator, KalmanEstimator

    q, r, pred, z = _estimation_problem(n)
    zl, pl = z.tolist(), pred.tolist()
    rows = []
    for impl in ("fast", "drawn_statistics", "reference"):
        est = EnKFEstimator(n_ensemble=100, implementation=impl)
        est.reset(_ctx(q, r, 1))
        if impl == "reference":
            times = _time_calls(lambda k, e=est: e.update(z[k], pred[k]), n)
        else:
            times = _time_calls(lambda k, e=est: e.update_floats(zl[k], pl[k]), n)
        rows.append({"estimator": f"EnKF N=100 ({impl})", **step_stats(times)})
    kf = KalmanEstimator()
    kf.reset(_ctx(q, r, 1))
    rows.append(
        {
            "estimator": "exact KF",
            **step_stats(_time_calls(lambda k: kf.update_floats(zl[k], pl[k]), n)),
        }
    )
    rows.append(_filterpy_row(q, r, pred, z, n))
    fast = rows[0]["median_us"]
    for row in rows:
        if math.isfinite(row.get("median_us", math.nan)):
            row["median_ratio_to_fast"] = row["median_us"] / fast
    return rows


def _filterpy_row(q, r, pred, z, n) -> dict[str, Any]:
    """filterpy's EnsembleKalmanFilter on the same problem (its forecast: fx + N(0, Q) draws).

    filterpy draws from numpy's global RNG; it is seeded here for this baseline only.
    """
    try:
        from filterpy.kalman import EnsembleKalmanFilter
    except ImportError as exc:  # pragma: no cover - a declared dependency
        return {"estimator": "filterpy EnsembleKalmanFilter N=100", "error": str(exc)}
    np.random.seed(0)
    state = {"k": 0}
    enkf = EnsembleKalmanFilter(
        x=np.zeros(3), P=np.diag(q), dim_z=3, dt=0.01, N=100,
        hx=lambda x: x, fx=lambda x, dt: pred[state["k"]],
    )  # fmt: skip
    enkf.Q, enkf.R = np.diag(q), np.diag(r)

    def step(k: int) -> None:
        state["k"] = k
        enkf.predict()
        enkf.update(z[k])

    m = max(1, n // 5)  # far slower than ours: fewer steps suffice
    return {"estimator": "filterpy EnsembleKalmanFilter N=100", **step_stats(_time_calls(step, m))}
