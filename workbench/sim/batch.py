"""The batched closed loop: B seeds of one (scenario, controller) stepped together.

`run_batch` returns the traces `runner.run` would return for each seed, one by one: every seed
keeps its own `SeedSequence` streams (plant, sensor, controller, current), drawn in the serial
order, and the plant and the built-in laws do the serial arithmetic with a leading seed axis,
so a seed's trace does not depend on the batch it is in (tested to 1e-9 against `run`).

Per seed, as in the serial loop: a non-finite command ends that seed as `failed` at that step,
a position error beyond the divergence bound (or a non-finite state) ends it as `diverged`; the
other seeds go on. A stopped seed's lane is still computed (its command zeroed, its state kept
finite) but never logged.

Per-seed runs instead (the result is the same, only slower) when the controller has no batch
protocol (`controllers.base.BatchController`) or declines it, the plant has a yaw model, a
per-step time budget is set (a batch step is not one controller step), or the controller raises
in `reset_batch` / `step_batch` or returns a wrong shape (the seeds still running are re-run).

Timing: a batched trace has `batched=True`, no per-step compute times and NaN wall time; the
cost of one controller step is measured by per-seed runs, never by a batch.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from controllers.base import ObservationBatch
from workbench.sim.batch_plant import BatchPlant, SeedNoise
from workbench.sim.runner import _options_of, control_context, plant_rotation, run, streams
from workbench.sim.scenario import Scenario
from workbench.sim.trace import Trace


def supports_batch(controller: Any) -> bool:
    """The controller has reset_batch/step_batch and does not decline them."""
    if not (callable(getattr(controller, "reset_batch", None))):
        return False
    if not callable(getattr(controller, "step_batch", None)):
        return False
    if callable(getattr(controller, "info", None)) and not callable(
        getattr(controller, "info_batch", None)
    ):
        return False  # per-run counters without a batch version: keep them per seed
    check = getattr(controller, "batch_supported", None)
    return bool(check()) if callable(check) else True


def can_batch(scenario: Scenario, controller: Any, step_budget_s: float | None = None) -> bool:
    return (
        step_budget_s is None
        and not scenario.plant_vehicle().has_yaw
        and supports_batch(controller)
    )


def run_batch(
    scenario: Scenario,
    controller_factory: Callable[[], Any],
    seeds: Sequence[int],
    step_budget_s: float | None = None,
) -> list[Trace]:
    """One trace per seed, in order: `run(scenario, controller_factory(), seed)` for each.

    `controller_factory()` builds a fresh controller; one instance steps the whole batch.
    """
    seeds = [int(s) for s in seeds]
    if not seeds:
        return []
    controller = controller_factory()
    if not can_batch(scenario, controller, step_budget_s):
        return [run(scenario, controller_factory(), s, step_budget_s) for s in seeds]
    traces = _batch_loop(scenario, controller, seeds)
    return [
        tr if tr is not None else run(scenario, controller_factory(), s)
        for tr, s in zip(traces, seeds, strict=True)
    ]


class _Lanes:
    """Per-seed logs, preallocated (B, n, 3), and where each seed stopped."""

    def __init__(self, b: int, n: int, traced_estimate: bool) -> None:
        self.eta = np.empty((b, n + 1, 3))
        self.nu = np.empty((b, n + 1, 3))
        self.tau = np.empty((b, n, 3))
        self.z = np.empty((b, n, 3))
        self.eta_hat = np.empty((b, n, 3)) if traced_estimate else None
        self.v_hat = np.empty((b, n, 3)) if traced_estimate else None
        self.done = np.full(b, n)
        self.status = ["ok"] * b
        self.reason = [""] * b
        self.fail_step: list[int | None] = [None] * b
        self.active = np.ones(b, dtype=bool)

    def stop(self, j: int, status: str, reason: str, step: int, done: int) -> None:
        self.active[j] = False
        self.status[j], self.reason[j], self.fail_step[j], self.done[j] = (
            status,
            reason,
            step,
            done,
        )


def _batch_loop(scenario: Scenario, controller: Any, seeds: list[int]) -> list[Trace | None]:
    """The batched loop; None for every seed when the controller misbehaved as a batch."""
    b = len(seeds)
    rngs = [streams(s) for s in seeds]
    n, T = scenario.n_steps, scenario.T
    t = np.arange(n + 2) * T
    pos_r, vel_r, acc_r = scenario.reference.sample(t)
    for arr in (t, pos_r, vel_r, acc_r):  # shared by every seed's trace and observation
        arr.setflags(write=False)
    noise = SeedNoise(scenario, rngs)
    plant = BatchPlant(scenario.plant_vehicle(), b, scenario.psi_c, scenario.dt)
    J = plant_rotation(scenario.psi_c)
    if noise.has_current:
        plant.cur = noise.current_earth(0) @ J  # J^T c per seed
    estimate = getattr(controller, "estimate_batch", None)
    lanes = _Lanes(b, n, estimate is not None)
    lanes.eta[:, 0] = plant.pos
    lanes.nu[:, 0] = plant.velocity()
    wants_oracle = bool(getattr(controller, "needs_oracle", False))
    try:
        controller.reset_batch([control_context(scenario, controller, r["controller"]) for r in rngs])
    except Exception:  # noqa: BLE001 - per-seed runs give each seed its own failure
        return [None] * b
    tau_max, bound, substeps = scenario.tau_max, scenario.divergence_bound, scenario.substeps
    saturate = tau_max < math.inf
    prev_nu = plant.velocity()
    ks = np.zeros(b, dtype=np.int64)
    ts = np.zeros(b)

    def view(row: np.ndarray) -> np.ndarray:
        return np.broadcast_to(row, (b, 3))

    with np.errstate(all="ignore"):  # stopped lanes may hold inf/NaN; they are never logged
        for k in range(n):
            vel = plant.velocity()
            z = vel + noise.measurement(k)
            z.setflags(write=False)
            ks.fill(k)
            ts.fill(k * T)
            obs = ObservationBatch(
                ks,
                ts,
                z,
                view(pos_r[k]),
                view(vel_r[k]),
                view(acc_r[k]),
                view(pos_r[k + 1]),
                view(vel_r[k + 1]),
                view(acc_r[k + 1]),
                prev_nu.copy() if wants_oracle else None,
            )
            try:
                tau = np.asarray(controller.step_batch(obs), dtype=float)
            except Exception:  # noqa: BLE001
                return _rerun_active(lanes, scenario, controller, seeds, (t, pos_r, vel_r))
            if tau.shape != (b, 3):
                return _rerun_active(lanes, scenario, controller, seeds, (t, pos_r, vel_r))
            bad = lanes.active & ~np.isfinite(tau).all(axis=1)
            for j in np.flatnonzero(bad):
                lanes.stop(j, "failed", f"step returned a non-finite command {tau[j].tolist()}", k, k)
            lanes.tau[:, k] = tau
            lanes.z[:, k] = z
            if estimate is not None:
                eh, vh = estimate()
                lanes.eta_hat[:, k] = eh
                lanes.v_hat[:, k] = vh
            cmd = np.minimum(np.maximum(tau, -tau_max), tau_max) if saturate else tau
            if noise.process and scenario.process_noise == "force":
                cmd = cmd + noise.process_noise(k)
            cmd = np.where(lanes.active[:, None], cmd, 0.0)
            prev_nu = vel
            plant.advance(cmd, substeps)
            if noise.process and scenario.process_noise == "velocity":
                plant.vel_rel = plant.vel_rel + noise.process_noise(k)
            if noise.has_current:
                plant.cur = noise.current_earth(k + 1) @ J
            pos, nu = plant.pos, plant.velocity()
            lanes.eta[:, k + 1] = pos
            lanes.nu[:, k + 1] = nu
            worst = np.abs(pos_r[k + 1] - pos).max(axis=1)
            out = lanes.active & ~(worst <= bound)  # also catches NaN
            for j in np.flatnonzero(out):
                w = float(worst[j])
                if math.isfinite(w) and np.isfinite(nu[j]).all():
                    why = f"position error {w:.3g} m beyond the bound {bound:g} m"
                else:
                    why = "non-finite vehicle state"
                lanes.stop(j, "diverged", why, k + 1, k + 1)
            if not lanes.active.all():
                _park(plant, lanes.active)
                if not lanes.active.any():
                    break
    info = _batch_info(controller, b)
    return [
        _trace(scenario, controller, lanes, j, s, t, pos_r, vel_r, info[j])
        for j, s in enumerate(seeds)
    ]


def _park(plant: BatchPlant, active: np.ndarray) -> None:
    """Keep stopped lanes finite (their numbers are never used again)."""
    idle = ~active
    plant.pos[idle] = 0.0
    plant.vel_rel[idle] = 0.0


def _rerun_active(lanes, scenario, controller, seeds, grid) -> list[Trace | None]:
    """The batch misbehaved at this step: seeds already stopped keep their traces (they are
    the serial ones); the others (None) are re-run per seed by the caller."""
    return [
        None if lanes.active[j] else _trace(scenario, controller, lanes, j, s, *grid, {})
        for j, s in enumerate(seeds)
    ]


def _batch_info(controller: Any, b: int) -> list[dict[str, float]]:
    fn = getattr(controller, "info_batch", None)
    if fn is None:
        return [{} for _ in range(b)]
    try:
        rows = list(fn())
        return [{str(k): float(v) for k, v in dict(r).items()} for r in rows]
    except Exception:  # noqa: BLE001 - counters are optional; the runs stand
        return [{} for _ in range(b)]


def _trace(scenario, controller, lanes: _Lanes, j, seed, t, pos_r, vel_r, info) -> Trace:
    """Seed j's trace: views of the batch's logs cut where the seed stopped."""
    done = int(lanes.done[j])
    nan = np.full((done, 3), np.nan)
    fail = lanes.fail_step[j]
    return Trace(
        t=t[: done + 1],
        eta=lanes.eta[j, : done + 1],
        nu=lanes.nu[j, : done + 1],
        eta_r=pos_r[: done + 1],
        v_r=vel_r[: done + 1],
        tau=lanes.tau[j, :done],
        z=lanes.z[j, :done],
        compute_ns=np.zeros(0, dtype=np.int64),
        eta_hat=nan if lanes.eta_hat is None else lanes.eta_hat[j, :done],
        v_hat=nan if lanes.v_hat is None else lanes.v_hat[j, :done],
        scenario=scenario.name,
        scenario_digest=scenario.digest(),
        controller=str(getattr(controller, "name", type(controller).__name__)),
        controller_options=_options_of(controller),
        seed=seed,
        T=scenario.T,
        steady_start=scenario.steady_start,
        status=lanes.status[j],
        reason=lanes.reason[j],
        fail_step=fail,
        fail_time=None if fail is None else fail * scenario.T,
        decision_period=int(getattr(controller, "decision_period", 1) or 1),
        used_oracle=bool(getattr(controller, "needs_oracle", False)),
        tau_limit=float(min(scenario.tau_max, float(getattr(controller, "tau_limit", math.inf)))),
        info=info,
        wall_s=math.nan,
        batched=True,
    )
