"""The batched closed loop: B seeds of one (scenario, controller) stepped together.

`run_batch` returns the traces `runner.run` would return for each seed, one by one: every seed
keeps its own `SeedSequence` streams (plant, sensor, controller, current), drawn in the serial
order, and the plant and the built-in laws do the serial arithmetic with a leading seed axis,
so a seed's trace does not depend on the batch it is in (tested to 1e-9 against `run`). The
true world's step between two controller calls is `workbench.sim.step_core.advance`, the same
function the per-seed runner calls, compiled here for B seeds (`batch_plant.BatchWorld`).

The seeds of one batch may also have different plants (`lane_key`: scenarios that differ only in
the plant's added mass, drag or buoyancy scalings), so a sweep of those runs as one batch: each
seed's plant is integrated with its own parameters, and nothing else in the loop differs.

Per seed, as in the serial loop: a non-finite command ends that seed as `failed` at that step,
a position error beyond the divergence bound (or a non-finite state) ends it as `diverged`; the
other seeds go on. A stopped seed's lane is held at rest (zero command and state, never
checked again) and its later rows are no part of its trace.

Per-seed runs instead (the result is the same, only slower) when the controller has no batch
protocol (`controllers.base.BatchController`) or declines it, the step core cannot batch the
plant (`step_core.batchable`: a yaw model), a per-step time budget is set (a batch step is not
one controller step), or the controller raises in `reset_batch` / `step_batch` or returns a
wrong shape (the seeds still running are re-run).

Timing: a batched trace has `batched=True`, no per-step compute times and NaN wall time; the
cost of one controller step is measured by per-seed runs, never by a batch.
"""

from __future__ import annotations

import math
import mmap
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from controllers.base import ObservationBatch
from workbench.sim.batch_plant import BatchWorld, ReferenceRows
from workbench.sim.context import control_context
from workbench.sim.declarations import declared_needs, declared_period, options_of
from workbench.sim.runner import run
from workbench.sim.scenario import Scenario
from workbench.sim.step_core import World, batchable, divergence_reason, lane_key, lane_vehicle
from workbench.sim.streams import streams
from workbench.sim.trace import Trace

__all__ = ["can_batch", "lane_key", "run_batch", "supports_batch"]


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
    """A batch step is not one controller step (no step budget), the step core batches the
    plant, and the controller has a batch version. (Scenarios that can share one batch:
    `lane_key`, from step_core.)"""
    return step_budget_s is None and batchable(scenario) and supports_batch(controller)


def run_batch(
    scenario: Scenario | Sequence[Scenario],
    controller_factory: Callable[[], Any],
    seeds: Sequence[int],
    step_budget_s: float | None = None,
) -> list[Trace]:
    """One trace per seed, in order: `run(scenario, controller_factory(), seed)` for each.

    `scenario` is one for every seed or one per seed (all with the same `lane_key`: a sweep of
    the plant's scalings runs as one batch). `controller_factory()` builds a fresh controller;
    one instance steps the whole batch.
    """
    seeds = [int(s) for s in seeds]
    scenarios = [scenario] * len(seeds) if isinstance(scenario, Scenario) else list(scenario)
    if len(scenarios) != len(seeds):
        raise ValueError(f"{len(scenarios)} scenarios for {len(seeds)} seeds")
    distinct = list({id(sc): sc for sc in scenarios}.values())  # a digest per object, not seed
    if len({lane_key(sc) for sc in distinct}) > 1:
        raise ValueError("a batch's scenarios may differ only in name and plant scalings")
    if not seeds:
        return []
    controller = controller_factory()
    if not all(can_batch(sc, controller, step_budget_s) for sc in distinct):
        return [
            run(sc, controller_factory(), s, step_budget_s)
            for sc, s in zip(scenarios, seeds, strict=True)
        ]
    traces = _batch_loop(scenarios, controller, seeds)
    return [
        tr if tr is not None else run(sc, controller_factory(), s)
        for tr, sc, s in zip(traces, scenarios, seeds, strict=True)
    ]


_POPULATE = getattr(mmap, "MAP_POPULATE", 0)
_POPULATE_FROM = 8 << 20  # bytes


def _log_array(shape: tuple[int, int, int]) -> np.ndarray:
    """An uninitialised float array; a large one is mapped with its pages populated at once.

    A log of 1000 seeds x 10,000 steps is ~240 MB; touching it page by page can cost more than
    the simulation on a machine with slow page faults, populating it in one call far less.
    """
    size = shape[0] * shape[1] * shape[2] * 8
    if not _POPULATE or size < _POPULATE_FROM:
        return np.empty(shape)
    flags = mmap.MAP_PRIVATE | mmap.MAP_ANONYMOUS | _POPULATE
    return np.frombuffer(mmap.mmap(-1, size, flags=flags), dtype=float).reshape(shape)


class _Lanes:
    """Per-seed logs, preallocated (B, n, 3), and where each seed stopped."""

    def __init__(self, b: int, n: int, traced_estimate: bool) -> None:
        # step-major (n, 3, B): one contiguous row written per step; a seed's log is a view
        self.eta = _log_array((n + 1, 3, b))
        self.nu = _log_array((n + 1, 3, b))
        self.tau = _log_array((n, 3, b))
        self.z = _log_array((n + 1, 3, b))  # row n: the measurement after the last step
        self.eta_hat = _log_array((n, 3, b)) if traced_estimate else None
        self.v_hat = _log_array((n, 3, b)) if traced_estimate else None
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


def _batch_loop(scenarios: list[Scenario], controller: Any, seeds: list[int]) -> list[Trace | None]:
    """The batched loop; None for every seed when the controller misbehaved as a batch.
    `scenarios[j]` is seed j's (one `lane_key`: they differ only in the plant)."""
    scenario = scenarios[0]  # everything but the plant is the same for every seed
    b = len(seeds)
    rngs = [streams(s) for s in seeds]
    n, T = scenario.n_steps, scenario.T
    t = np.arange(n + 2) * T
    pos_r, vel_r, acc_r = scenario.reference.sample(t)
    for arr in (t, pos_r, vel_r, acc_r):  # shared by every seed's trace and observation
        arr.setflags(write=False)
    vehicles = _per_scenario(scenarios, lane_vehicle)
    core = BatchWorld(World.of(scenario), vehicles, rngs)
    estimate = getattr(controller, "estimate_batch", None)
    lanes = _Lanes(b, n, estimate is not None)
    core.start(pos_r[0], *(log[0].reshape(-1) for log in (lanes.eta, lanes.nu, lanes.z)))
    try:
        wants_oracle = declared_needs(controller)[0]
        controller.reset_batch(
            [
                control_context(sc, controller, r["controller"])
                for sc, r in zip(scenarios, rngs, strict=True)
            ]
        )
        declared_period(controller)
    except Exception:  # noqa: BLE001 - per-seed runs give each seed its own failure
        return [None] * b
    bound = core.settings.bound
    fixes = BatchPositionFixes(scenario, rngs, n)
    reference = ReferenceRows(pos_r, vel_r, acc_r, b)
    # per-step views made once: each seed's k and t (stride 0 along the seeds, read-only), the
    # logs' rows flat (3B,) for the step core, and z(k) seed-major and read-only for the law
    ks = np.broadcast_to(np.arange(n)[:, None], (n, b))
    ts = np.broadcast_to((np.arange(n) * T)[:, None], (n, b))
    flat = [log.reshape(len(log), 3 * b) for log in (lanes.eta, lanes.nu, lanes.z, lanes.tau)]
    eta_f, nu_f, z_f, tau_f = flat
    z_seeds = lanes.z.transpose(0, 2, 1).view()
    z_seeds.setflags(write=False)
    eta_seeds, nu_seeds = lanes.eta.transpose(0, 2, 1), lanes.nu.transpose(0, 2, 1)
    step_batch = controller.step_batch
    oracle = None

    with np.errstate(all="ignore"):  # stopped lanes may hold inf/NaN; they are never logged
        for k in range(n):
            if wants_oracle:
                oracle = nu_seeds[max(k - 1, 0)].copy()
            obs = ObservationBatch(
                ks[k], ts[k], z_seeds[k], *reference.at(k), oracle, *fixes.at(k, lanes.eta)
            )
            try:
                tau = np.asarray(step_batch(obs), dtype=float)
            except Exception:  # noqa: BLE001
                return _rerun_active(lanes, scenarios, controller, seeds, (t, pos_r, vel_r))
            if tau.shape != (b, 3):
                return _rerun_active(lanes, scenarios, controller, seeds, (t, pos_r, vel_r))
            lanes.tau[k] = tau.T
            if estimate is not None:
                eh, vh = estimate()
                lanes.eta_hat[k] = eh.T
                lanes.v_hat[k] = vh.T
            step = (k, tau_f[k], pos_r[k + 1], eta_f[k], eta_f[k + 1], nu_f[k + 1], z_f[k + 1])
            outside = core.advance(*step)
            stopped = outside < 0  # a running lane's command is not finite: nothing moved
            if stopped:
                bad = lanes.active & ~np.isfinite(tau).all(axis=1)
                for j in np.flatnonzero(bad):
                    why = f"step returned a non-finite command {tau[j].tolist()}"
                    lanes.stop(j, "failed", why, k, k)
                core.hold(lanes.active)  # a stopped lane is held at rest through the step
                outside = core.advance(*step)
            if outside:
                _diverged(lanes, pos_r[k + 1], eta_seeds[k + 1], nu_seeds[k + 1], bound, k + 1)
                core.hold(lanes.active)
                stopped = True
            if stopped and not lanes.active.any():
                break
    info = _batch_info(controller, b)
    metas = _metas(scenarios, controller)
    return [_trace(metas[j], lanes, j, s, t, pos_r, vel_r, info[j]) for j, s in enumerate(seeds)]


class BatchPositionFixes:
    """`workbench.sim.sensors.PositionFixes` for B seeds: each seed's fix from its own
    position stream, (B, 3) per step; nothing when the position is never measured."""

    def __init__(self, scenario: Scenario, rngs: list[dict[str, Any]], n: int) -> None:
        self.on = scenario.position != "dead_reckoned"
        self.age = 1 if scenario.position == "one_step" else 0
        sigma = scenario.position_sigma
        self.noise = None
        if self.on and sigma > 0:
            self.noise = np.stack([r["position"].standard_normal((n, 3)) * sigma for r in rngs])

    def at(self, k: int, eta_log: np.ndarray) -> tuple[np.ndarray | None, int]:
        """(eta_fix (B, 3) or None, its age) at step k; eta_log is (n + 1, 3, B)."""
        if not self.on:
            return None, 0
        age = self.age if k >= 1 else 0
        fix = eta_log[k - age].T
        if self.noise is not None:
            fix = fix + self.noise[:, k]
        return np.ascontiguousarray(fix), age


def _diverged(
    lanes: _Lanes, ref: np.ndarray, pos: np.ndarray, nu: np.ndarray, bound: float, step: int
) -> None:
    """Stop every running seed whose position error left the bound at this step (pos, nu:
    (B, 3), ref: (3,)); the reason as the per-seed runner words it."""
    worst = np.abs(ref - pos).max(axis=1)
    for j in np.flatnonzero(lanes.active & ~(worst <= bound)):
        why = divergence_reason(pos[j].tolist(), nu[j].tolist(), ref.tolist(), bound)
        lanes.stop(j, "diverged", why, step, step)


def _rerun_active(lanes, scenarios, controller, seeds, grid) -> list[Trace | None]:
    """The batch misbehaved at this step: seeds already stopped keep their traces (they are
    the serial ones); the others (None) are re-run per seed by the caller."""
    metas = _metas(scenarios, controller)
    return [
        None if lanes.active[j] else _trace(metas[j], lanes, j, s, *grid, {})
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


def _metas(scenarios: list[Scenario], controller: Any) -> list[dict[str, Any]]:
    """Each seed's Trace fields common to its scenario."""
    return _per_scenario(scenarios, lambda sc: _meta(sc, controller))


def _per_scenario(scenarios: Sequence[Scenario], make: Callable[[Scenario], Any]) -> list[Any]:
    """make(scenario) for each seed's scenario, computed once per scenario object, not per seed
    (a digest, a vehicle or a trace header per seed was a visible share of a large batch)."""
    made: dict[int, Any] = {}
    for sc in scenarios:
        if id(sc) not in made:
            made[id(sc)] = make(sc)
    return [made[id(sc)] for sc in scenarios]


def _meta(scenario: Scenario, controller: Any) -> dict[str, Any]:
    """The Trace fields common to every seed of the batch (computed once)."""
    return {
        "scenario": scenario.name,
        "scenario_digest": scenario.digest(),
        "controller": str(getattr(controller, "name", type(controller).__name__)),
        "controller_options": options_of(controller),
        "T": scenario.T,
        "steady_start": scenario.steady_start,
        "decision_period": declared_period(controller),
        "used_oracle": bool(getattr(controller, "needs_oracle", False)),
        "tau_limit": float(
            min(scenario.tau_max, float(getattr(controller, "tau_limit", math.inf)))
        ),
        "wall_s": math.nan,
        "batched": True,
    }


def _trace(meta: dict[str, Any], lanes: _Lanes, j: int, seed: int, t, pos_r, vel_r, info) -> Trace:
    """Seed j's trace: views of the batch's logs cut where the seed stopped."""
    done = int(lanes.done[j])
    nan = np.full((done, 3), np.nan)
    fail = lanes.fail_step[j]
    return Trace(
        t=t[: done + 1],
        eta=lanes.eta[: done + 1, :, j],
        nu=lanes.nu[: done + 1, :, j],
        eta_r=pos_r[: done + 1],
        v_r=vel_r[: done + 1],
        tau=lanes.tau[:done, :, j],
        z=lanes.z[:done, :, j],
        compute_ns=np.zeros(0, dtype=np.int64),
        eta_hat=nan if lanes.eta_hat is None else lanes.eta_hat[:done, :, j],
        v_hat=nan if lanes.v_hat is None else lanes.v_hat[:done, :, j],
        seed=seed,
        status=lanes.status[j],
        reason=lanes.reason[j],
        fail_step=fail,
        fail_time=None if fail is None else fail * meta["T"],
        info=info,
        **{**meta, "controller_options": dict(meta["controller_options"])},
    )
