"""Time every QP backend's whole MPC `step` on one recorded closed loop (`workbench bench`)."""

from __future__ import annotations

import math
import time
from dataclasses import replace
from typing import Any

import numpy as np

from controllers.base import ControlContext, Observation
from controllers.mpc import MPCController
from controllers.qp_backends import all_backend_pairs
from workbench.sim.runner import control_context, run, streams
from workbench.sim.scenario import builtin_scenario


class _Recorder:
    """Wraps a controller and keeps every observation (to replay one closed loop to all)."""

    def __init__(self, inner: MPCController) -> None:
        self.inner = inner
        self.name = inner.name
        self.needs_nominal_model = True
        self.observations: list[Observation] = []

    def reset(self, ctx: ControlContext) -> None:
        self.ctx = ctx
        self.inner.reset(ctx)
        self.decision_period = self.inner.decision_period

    def step(self, obs: Observation) -> np.ndarray:
        self.observations.append(obs)
        return self.inner.step(obs)


def _replay(
    ctrl: MPCController, sc: Any, observations: list[Observation], clock: Any
) -> np.ndarray:
    """Reset `ctrl` and time each of its steps on the recorded observations with `clock`."""
    ctrl.reset(control_context(sc, ctrl, streams(sc.seed)["controller"]))
    times = np.zeros(len(observations), dtype=np.int64)
    for k, obs in enumerate(observations):
        t0 = clock()
        ctrl.step(obs)
        times[k] = clock() - t0
    return times


def bench_backends(
    n: int = 400,
    pairs: list[tuple[str, str]] | None = None,
    scenario: str = "paper-case1-mpc",
    options: dict[str, Any] | None = None,
    repeats: int = 1,
) -> list[dict[str, Any]]:
    """Time each backend's whole `step` on one recorded closed-loop sequence (n decisions).

    The sequence is a run of the default MPC on `scenario`; every backend replays the same
    observations from a fresh reset, `repeats` times (pooled). Reported per backend, at decision
    steps (what the runner's compute-time metric uses): median, p95 and min of the wall time
    (perf_counter_ns), and the median CPU time of the thread (thread_time_ns, one more replay),
    which leaves out time the process spent descheduled on a busy machine; plus the median of
    the hold steps in between, the backend's own mean solve time where it reports one, and the
    failure count. By default every backend but `numpy` (it fails whenever a limit binds).
    """
    base = dict(options or {})
    sc = builtin_scenario(scenario)
    probe = MPCController(**base)
    duration = n * probe.options.ts
    duration = round(duration / sc.T) * sc.T
    sc = replace(sc, duration=duration, steady_start=min(sc.steady_start, duration / 2))
    recorder = _Recorder(probe)
    run(sc, recorder, seed=sc.seed)
    observations = recorder.observations
    if pairs is None:
        pairs = all_backend_pairs(for_control=True)
    results = []
    for backend, solver in pairs:
        ctrl = MPCController(**{**base, "backend": backend, "solver": solver})
        walls = [_replay(ctrl, sc, observations, time.perf_counter_ns) for _ in range(repeats)]
        info = ctrl.info()
        cpu = _replay(ctrl, sc, observations, time.thread_time_ns)
        period = ctrl.decision_period
        decide = np.concatenate([w[::period] for w in walls]) / 1e3
        hold = np.concatenate([np.delete(w, np.s_[::period]) for w in walls]) / 1e3
        results.append(
            {
                "backend": backend,
                "solver": solver,
                "name": f"{backend}-{solver}",
                "decisions": int(len(decide)),
                "step_median_us": float(np.median(decide)),
                "step_p95_us": float(np.percentile(decide, 95)),
                "step_min_us": float(np.min(decide)),
                "step_cpu_median_us": float(np.median(cpu[::period])) / 1e3,
                "hold_step_median_us": float(np.median(hold)) if len(hold) else math.nan,
                "solver_time_us_mean": info.get("solver_time_ns_mean", math.nan) / 1e3,
                "solver_failures": int(info["solver_failures"]),
            }
        )
    return results
