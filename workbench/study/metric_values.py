"""A researcher's metric computed from the stored traces of finished runs, never by running a
simulation again: each study run keeps its trace (every 0.1 s: time, true, reference and
believed position, the command) in the results database, and a metric function is applied to
it when the report is rendered.

The trace it gets is a `workbench.sim.trace.Trace` at the stored period (`T` = 0.1 s): the
arrays the database keeps are filled in (`t`, `eta`, `eta_r`, `eta_hat`, `tau`, and `nu`, the
body velocity, for runs stored by code that keeps it), the others (`v_r`, `z`, `compute_ns`,
`v_hat`) are NaN or empty, which is said in docs/studies.md. A metric that raises, returns NaN, or
returns another number of values than 1 or 3 gives that run a reason instead of a value; every
other run and metric keeps its value.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from typing import Any

import numpy as np

from workbench.sim.trace import Trace
from workbench.study.metric_registry import Metric, with_shape

NO_TRACE = "no stored trace for this run (re-run the study to keep one per run)"


@dataclass(frozen=True)
class RunRef:
    """What a metric needs to know of a run besides its trace."""

    run_id: str
    scenario: str
    controller: str
    seed: int
    steady_start: float


def stored_trace(stored: dict[str, Any], ref: RunRef) -> Trace:
    """The `Trace` of a stored trace dict (`ResultStore.load_trace`), at its stored period."""
    t = np.asarray(stored["t"], float)
    n = len(t)
    eta = np.asarray(stored["eta"], float).reshape(-1, 3)
    eta_r = np.asarray(stored["eta_r"], float).reshape(-1, 3)
    tau = np.asarray(stored["tau"], float).reshape(-1, 3)
    hat = np.asarray(stored["eta_hat"], float).reshape(-1, 3)
    steps = len(tau)
    nan_n = np.full((n, 3), np.nan)
    period = float(np.median(np.diff(t))) if n > 1 else math.nan
    fail_time = stored.get("fail_time")
    nu = np.asarray(stored.get("nu", ()), float).reshape(-1, 3)
    return Trace(
        t=t,
        eta=eta,
        nu=nu if len(nu) == n else nan_n.copy(),
        eta_r=eta_r,
        v_r=nan_n.copy(),
        tau=tau,
        z=np.full((steps, 3), np.nan),
        compute_ns=np.zeros(0, np.int64),
        eta_hat=hat,
        v_hat=np.full((len(hat), 3), np.nan),
        scenario=ref.scenario,
        controller=ref.controller,
        seed=int(ref.seed),
        T=period,
        steady_start=float(ref.steady_start),
        status=str(stored.get("status", "ok")),
        fail_time=None if fail_time is None else float(fail_time),
    )


def _shape(value: Any) -> np.ndarray:
    return np.asarray(value, float).reshape(-1)


def compute(
    metric: Metric,
    runs: Iterable[RunRef],
    load: Callable[[str], dict[str, Any] | None],
) -> tuple[Metric, dict[str, tuple[list[float] | None, str]]]:
    """(the metric with its shape known, {run id: (values or None, reason)}): its function on
    each run's stored trace; a raising or NaN result is a reason, never an exception."""
    fn = metric.function
    out: dict[str, tuple[list[float] | None, str]] = {}
    sizes: list[int] = []
    for ref in runs:
        stored = load(ref.run_id)
        if stored is None:
            out[ref.run_id] = (None, NO_TRACE)
            continue
        try:
            values = _shape(fn(stored_trace(stored, ref)))  # type: ignore[misc]
        except Exception as exc:  # noqa: BLE001 - the researcher's code: a reason, not a crash
            out[ref.run_id] = (None, f"{metric.name} raised {type(exc).__name__}: {exc}")
            continue
        if values.size not in (1, 3):
            out[ref.run_id] = (
                None,
                f"{metric.name} returned {values.size} values; expected 1 or 3",
            )
            continue
        if not np.isfinite(values).all():
            out[ref.run_id] = (None, f"{metric.name} returned NaN or an infinite value")
            continue
        sizes.append(int(values.size))
        out[ref.run_id] = (values.tolist(), "")
    per_axis = metric.per_axis if metric.shape_known else bool(sizes) and max(sizes) == 3
    want = 3 if per_axis else 1
    for rid, (values, _why) in out.items():
        if values is not None and len(values) != want:
            out[rid] = (None, f"{metric.name} returned {len(values)} values; expected {want}")
    return with_shape(metric, per_axis), out
