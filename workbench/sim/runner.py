"""The closed loop: one run = scenario x controller x seed -> Trace.

Per control step k (t = kT):
  1. the sensor returns z(k) = v(kT) + N(0, R) (measurement stream), or the true v(kT) when the
     scenario reads eq. (46) literally (`measurement = "true"`: the filters still assume R);
  2. the controller sees only `Observation` (z, reference at k and k+1, a position fix when the
     scenario's `position` sensor gives one -- eta(k), or eta(k-1) in the one-step reading, plus
     N(0, position_sigma^2) from the position stream, `workbench.sim.sensors` -- and, only if it
     declares `needs_oracle`, the true v((k-1)T)); its `step` is timed with perf_counter_ns;
  3. the true world takes one step (`workbench.sim.step_core.advance`, the code the batched
     loop runs too): the command is clipped to the scenario's thruster limit (if any), plus
     process noise in `force` mode, and held (zero-order hold) while the plant integrates T/dt
     RK4 steps of dt; in `velocity` mode a process-noise kick sqrt(T) N(0, Q) is added to the
     velocity (N(0, Q) in `per_step` mode, eq. 42/44); the sensor reads z(k+1), and the
     position is checked against the bound.

Randomness (common random numbers): SeedSequence(seed) spawns independent streams for plant
process noise, measurement noise, the controller's own draws and the ocean current. All plant
and sensor noise of a run is drawn before the loop (`seed_noise.SeedNoise`), so two controllers
on one seed see the same realisation bit for bit, whatever they do.

Failure handling: whatever the controller raises in reset/step/estimate (SystemExit and its
own KeyboardInterrupt included: only a SIGINT to this process is the user's, see
workbench.sim.interrupts), a command that is not 3 finite real numbers, an estimate of the
wrong shape, a non-numeric `tau_limit`, a step slower than `step_budget_s` (stopped while it
runs, by SIGALRM in the main thread) or a run past `deadline_s` ends the run as `failed` with
the reason (naming the controller's file and line) and the step; the formatted traceback is kept
in `Trace.traceback`. A non-finite state or a position error beyond the scenario's
`divergence_bound` ends it as `diverged` with the time. The partial trace is kept either way.
"""

from __future__ import annotations

import contextlib
import gc
import math
import sys
import time

import numpy as np

from controllers.base import Controller, Observation
from workbench.sim.context import control_context, nominal_model  # noqa: F401 - re-exported
from workbench.sim.controller_returns import (
    command_floats,
    estimates,
    info_floats,
    log_rows,
    raised,
    timeout_reason,
    traceback_text,
)
from workbench.sim.declarations import (
    BadDeclaration,
    declared_limits,
    declared_needs,
    options_of,
)
from workbench.sim.interrupts import (
    StepTimeout,
    alarm_handler,
    alarms_available,
    arm,
    disarm,
    is_user_interrupt,
)
from workbench.sim.model import Plant
from workbench.sim.scenario import Scenario
from workbench.sim.seed_noise import SeedNoise
from workbench.sim.sensors import position_fixes
from workbench.sim.step_core import (
    NO_PLANT,
    RUNNING,
    ZERO3,
    World,
    advance,
    advance_yaw,
    divergence_reason,
    lane_vehicle,
    plant_rows,
)
from workbench.sim.step_core import start as start_world
from workbench.sim.streams import streams
from workbench.sim.trace import Trace


def run(
    scenario: Scenario,
    controller: Controller,
    seed: int | None = None,
    step_budget_s: float | None = None,
    deadline_s: float | None = None,
    deadline_start: float | None = None,
) -> Trace:
    """Simulate one closed-loop run; never raises for a misbehaving controller (see module doc).

    `step_budget_s` limits each step, `deadline_s` the whole run (reset included); both are
    enforced while the controller runs when this is the main thread, else checked afterwards.
    The deadline counts from `deadline_start` (a `time.perf_counter()` reading; default: now),
    so time spent before the run, constructing the controller, can count too."""
    seed = scenario.seed if seed is None else seed
    rngs = streams(seed)
    n, T = scenario.n_steps, scenario.T
    t = np.arange(n + 2) * T  # t_k = k T exactly as the controller sees it
    pos_r, vel_r, acc_r = scenario.reference.sample(t)  # k = 0..n+1: one step of preview
    for arr in (pos_r, vel_r, acc_r):  # observations are views: a controller cannot edit them
        arr.setflags(write=False)
    pos_list = pos_r.tolist()
    world = World.of(scenario)
    # process noise, current (body frame) and measurement noise per step, as lists of 3 floats
    noise = SeedNoise(world, [rngs], chunk=n)
    proc_rows, cur_rows, meas_rows = noise.lists()
    settings = world.settings(1)
    vehicle = lane_vehicle(scenario)
    if vehicle.has_yaw:  # the 4-DOF plant holds its own state
        step_world, plant = advance_yaw, Plant(vehicle, psi_c=world.psi_c, dt=world.dt)
    else:
        step_world, plant = advance, plant_rows([vehicle])
    # earth position, velocity relative to the water, advance's scratch; nu(0), z(0)
    pos, vel, tnet, moved, nu, z_next = ([0.0, 0.0, 0.0] for _ in range(6))
    idle = (False, False, False)
    start_world(advance, settings, NO_PLANT, cur_rows[0], meas_rows[0], pos_list[0], ZERO3, idle,
                vel, tnet, moved, pos, nu, z_next)  # fmt: skip
    at_start = (pos, nu, z_next, vel, tnet, moved)
    compiled = None if vehicle.has_yaw else compiled_world(noise, settings, plant, at_start)
    if compiled is not None:  # the world's step compiled: it writes whole-run arrays by index
        world_step, sf, plant2d, noise9, buf, log, eta_v, nu_v, z_v = compiled
        pos, nu, z_next = eta_v[0], nu_v[0], z_v[0]
    # logs are Python lists of rows (an append is far cheaper than a numpy row assignment)
    eta_log: list = [pos]
    nu_log: list = [nu]
    tau_log: list = []
    z_log: list = []
    compute: list[int] = []
    est_log: list = []

    name = str(getattr(controller, "name", type(controller).__name__))
    wants_oracle = wants_model = False
    status, reason, fail_step, tb_text = "ok", "", None, ""
    start = time.perf_counter()
    began = start if deadline_start is None else deadline_start
    deadline_at = math.inf if deadline_s is None else began + deadline_s
    timed = (step_budget_s is not None or deadline_s is not None) and alarms_available()
    timer = contextlib.ExitStack()
    if timed:
        timer.enter_context(alarm_handler())
    try:
        if deadline_s is not None and timed:
            arm(deadline_at - time.perf_counter())
        wants_oracle, wants_model = declared_needs(controller)  # as control_context reads them
        controller.reset(control_context(scenario, controller, rngs["controller"]))
        if deadline_s is not None and timed:
            disarm()
        tau_limit, decision_period = declared_limits(controller)
    except BaseException as exc:  # noqa: BLE001 - a broken controller is data, not a crash
        if isinstance(exc, KeyboardInterrupt) and is_user_interrupt():
            timer.close()
            raise
        if isinstance(exc, StepTimeout):
            reason = f"reset did not finish within the run deadline {deadline_s:g} s (stopped)"
        elif isinstance(exc, BadDeclaration):
            reason = str(exc)
        else:
            reason = raised("reset", exc, controller)
        status, fail_step = "failed", 0
        tb_text = "" if isinstance(exc, BadDeclaration) else traceback_text(exc)
        tau_limit, decision_period = math.inf, 1
        wants_oracle = wants_model = False
        n_run = 0
    else:
        n_run = n
    estimate = getattr(controller, "estimate", None)
    fixes = position_fixes(scenario, rngs["position"], n_run)
    budget_ns = math.inf if step_budget_s is None else step_budget_s * 1e9
    per_step_alarm = timed and step_budget_s is not None
    # row views made once: per-step indexing of a list is far cheaper than of an array
    pos_rows, vel_rows, acc_rows = list(pos_r), list(vel_r), list(acc_r)
    times = [k * T for k in range(n_run)]
    clock = time.perf_counter_ns
    isfinite = math.isfinite
    ndarray, f64, shape3 = np.ndarray, np.dtype(float), (3,)
    log_eta, log_nu, log_tau, log_z = eta_log.append, nu_log.append, tau_log.append, z_log.append
    log_compute, log_est = compute.append, est_log.append
    prev_nu = nu
    k = 0
    # The cyclic garbage collector is paused during the loop, as timeit does: its pauses (up
    # to tens of ms once the logs hold many objects) are not the controller's cost, and the
    # loop makes no reference cycles. It is restored afterwards, whatever happens.
    gc_was_enabled = gc.isenabled()
    gc.disable()
    try:
        if timed and deadline_s is not None and not per_step_alarm and n_run:
            arm(deadline_at - time.perf_counter())  # once per run: the loop is not slowed
        for k in range(n_run):
            zl = z_next  # the measurement of nu(k), read at the end of the previous step
            obs = Observation(
                k,
                times[k],
                np.array(zl),
                pos_rows[k],
                vel_rows[k],
                acc_rows[k],
                pos_rows[k + 1],
                vel_rows[k + 1],
                acc_rows[k + 1],
                np.array(prev_nu) if wants_oracle else None,
                *(() if fixes is None else fixes.at(k, eta_log)),
            )
            try:
                if per_step_alarm:  # outside the timed span: the timer is not the step's cost
                    arm(min(step_budget_s, deadline_at - time.perf_counter()))
                t0 = clock()
                tau = controller.step(obs)
                elapsed = clock() - t0
                if per_step_alarm:
                    disarm()
            except BaseException as exc:  # noqa: BLE001 - whatever a step raises is its failure
                if per_step_alarm:
                    disarm()
                if isinstance(exc, KeyboardInterrupt) and is_user_interrupt():
                    raise
                status, fail_step, tb_text = "failed", k, traceback_text(exc)
                if isinstance(exc, StepTimeout):
                    reason = timeout_reason(
                        time.perf_counter() >= deadline_at, step_budget_s, deadline_s
                    )
                else:
                    reason = raised("step", exc, controller)
                break
            log_compute(elapsed)
            # the common case inline (a float (3,) array); anything else is checked in full
            if tau.__class__ is ndarray and tau.shape == shape3 and tau.dtype == f64:
                cmd = tau.tolist()
                if not (isfinite(cmd[0]) and isfinite(cmd[1]) and isfinite(cmd[2])):
                    cmd = f"step returned a non-finite command {cmd}"
            else:
                cmd = command_floats(tau)
                tau = np.array(cmd) if cmd.__class__ is list else tau
            if cmd.__class__ is str:
                status, reason, fail_step = "failed", cmd, k
                break
            if elapsed > budget_ns:
                status, fail_step = "failed", k
                reason = (
                    f"step took {elapsed / 1e6:.3f} ms, over the budget {step_budget_s * 1e3:g} ms"
                )
                break
            log_tau(cmd)
            log_z(zl)
            if estimate is not None:
                try:
                    log_est(estimate())
                except BaseException as exc:  # noqa: BLE001
                    if isinstance(exc, KeyboardInterrupt) and is_user_interrupt():
                        raise
                    status, fail_step, tb_text = "failed", k, traceback_text(exc)
                    reason = raised("estimate()", exc, controller)
                    break
            # the true world's step (step_core.advance), logged as fresh lists or rows
            prev_nu = nu
            if compiled is not None:  # (a command array of another layout: a copy)
                if not (tau.flags.c_contiguous and tau.flags.writeable):
                    tau = np.array(cmd)
                outside = world_step(sf, plant2d, tau, noise9, pos_r, k, buf, log)
                pos, nu, z_next = eta_v[k + 1], nu_v[k + 1], z_v[k + 1]
            else:
                pos_next, nu, z_next = [0.0, 0.0, 0.0], [0.0, 0.0, 0.0], [0.0, 0.0, 0.0]
                outside = step_world(
                    settings, plant, cmd, proc_rows[k], cur_rows[k], cur_rows[k + 1],
                    meas_rows[k + 1], pos_list[k + 1], RUNNING, pos, vel, tnet, moved,
                    pos_next, nu, z_next,
                )  # fmt: skip
                pos = pos_next
            log_eta(pos)
            log_nu(nu)
            if outside:
                status, fail_step = "diverged", k + 1
                reason = divergence_reason(pos, nu, pos_list[k + 1], settings.bound)
                break
    except StepTimeout:  # the run deadline fired outside a controller call
        status, fail_step = "failed", k
        reason = timeout_reason(True, step_budget_s, deadline_s)
    finally:
        timer.close()
        if gc_was_enabled:
            gc.enable()

    done = (k + 1) if status == "diverged" else (fail_step if status == "failed" else n_run)
    wall = time.perf_counter() - start
    if status == "ok" and time.perf_counter() > deadline_at:  # no timer available
        status, fail_step, done = "failed", n_run, n_run
        reason = f"run took {wall:.3g} s, over the run deadline {deadline_s:g} s"
    est = est_log[:done]
    eta_hat, v_hat, bad = estimates(est, done)
    if bad is not None:
        (fail_step, reason), status, tb_text = bad, "failed", ""
        done = fail_step
        eta_hat, v_hat = eta_hat[:done], v_hat[:done]
    info_fn = getattr(controller, "info", None)
    info: dict[str, float] = {}
    if info_fn is not None and n_run:
        bad_info = ""
        try:
            info, bad_info = info_floats(info_fn())
        except BaseException as exc:  # noqa: BLE001 - a broken info() fails its run, as documented
            if isinstance(exc, KeyboardInterrupt) and is_user_interrupt():
                raise
            info, bad_info = {}, raised("info()", exc, controller)
            if status == "ok":
                tb_text = traceback_text(exc)
        if bad_info and status == "ok":
            status, fail_step, reason = "failed", done, bad_info
    return Trace(
        t=t[: done + 1].copy(),
        eta=log_rows(eta_log[: done + 1]),
        nu=log_rows(nu_log[: done + 1]),
        eta_r=pos_r[: done + 1].copy(),
        v_r=vel_r[: done + 1].copy(),
        tau=log_rows(tau_log[:done]),
        z=log_rows(z_log[:done]),
        compute_ns=np.array(compute[:done], dtype=np.int64),
        eta_hat=eta_hat,
        v_hat=v_hat,
        scenario=scenario.name,
        scenario_digest=scenario.digest(),
        controller=name,
        controller_options=options_of(controller),
        seed=seed,
        T=T,
        steady_start=scenario.steady_start,
        status=status,
        reason=reason,
        fail_step=fail_step,
        fail_time=None if fail_step is None else fail_step * T,
        decision_period=decision_period,
        used_oracle=wants_oracle,
        used_nominal_model=wants_model,
        tau_limit=float(min(scenario.tau_max, tau_limit)),
        info=info,
        wall_s=wall,
        traceback=tb_text,
    )


def compiled_world(noise: SeedNoise, settings, plant, at_start: tuple) -> tuple | None:
    """The compiled world step and its arrays (workbench.sim.serial_kernel), from the
    interpreted start (position, nu(0), z(0), the relative velocity, advance's scratch); None
    where numba is not loaded already: its import costs a short run more than the step saves
    (the numbers are the same either way)."""
    if "numba" not in sys.modules:
        return None
    from workbench.sim import serial_kernel as sk

    n = noise.proc.shape[0]
    pos, nu, z, *scratch = at_start
    log = np.zeros((n, 9))
    log[0] = [*pos, *nu, *z]
    noise9 = np.concatenate([noise.proc, noise.cur, noise.meas], axis=1)
    buf = np.array(scratch, float)  # the relative velocity and advance's scratch
    rows = (list(log[:, i : i + 3]) for i in (sk.ETA, sk.NU, sk.Z))
    return (sk.world_step, sk.settings_array(settings), np.array(plant, float), noise9, buf, log,
            *rows)  # fmt: skip
