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
import dataclasses
import gc
import inspect
import math
import time
import traceback
from collections.abc import Iterator, Mapping
from itertools import chain
from pathlib import Path
from typing import Any

import numpy as np

from controllers.base import Controller, Observation
from workbench.sim.context import control_context, nominal_model  # noqa: F401 - re-exported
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
from workbench.sim.trace import Trace

# a new stream goes last: SeedSequence children are numbered, so the others keep their draws
STREAMS = ("process", "measurement", "controller", "current", "position")


class Streams(Mapping[str, np.random.Generator]):
    """The independent random streams of one run, by purpose, each built when first asked for.

    Stream i is child i of `SeedSequence(seed)` (`SeedSequence(seed).spawn(...)[i]` is
    `SeedSequence(seed, spawn_key=(i,))`), so building it late gives the same draws; a run
    without a current or a position fix never pays for those generators (a batch of many short
    runs spends more on building streams than on some of its steps).
    """

    __slots__ = ("_built", "_seed")

    def __init__(self, seed: int | None) -> None:
        # no seed: fresh entropy, once, shared by every stream (as one parent sequence)
        self._seed = np.random.SeedSequence().entropy if seed is None else seed
        self._built: dict[str, np.random.Generator] = {}

    def __getitem__(self, name: str) -> np.random.Generator:
        rng = self._built.get(name)
        if rng is None:
            if name not in STREAMS:
                raise KeyError(name)
            i = STREAMS.index(name)
            seq = np.random.SeedSequence(self._seed, spawn_key=(i,))
            rng = self._built[name] = np.random.Generator(np.random.PCG64(seq))
        return rng

    def __iter__(self) -> Iterator[str]:
        return iter(STREAMS)

    def __len__(self) -> int:
        return len(STREAMS)


def streams(seed: int | None) -> Streams:
    """The independent random streams of one run, by purpose."""
    return Streams(seed)


def _options_of(controller: Any) -> dict[str, Any]:
    opts = getattr(controller, "options", None)
    if opts is not None and dataclasses.is_dataclass(opts):
        return dataclasses.asdict(opts)
    return dict(opts) if isinstance(opts, dict) else {}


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
    proc_rows, cur_rows, meas_rows = SeedNoise(world, [rngs], chunk=n).lists()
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
        tau_limit, decision_period = _declared(controller)
    except BaseException as exc:  # noqa: BLE001 - a broken controller is data, not a crash
        if isinstance(exc, KeyboardInterrupt) and is_user_interrupt():
            timer.close()
            raise
        if isinstance(exc, StepTimeout):
            reason = f"reset did not finish within the run deadline {deadline_s:g} s (stopped)"
        elif isinstance(exc, _BadDeclaration):
            reason = str(exc)
        else:
            reason = _raised("reset", exc, controller)
        status, fail_step = "failed", 0
        tb_text = "" if isinstance(exc, _BadDeclaration) else _traceback_text(exc)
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
                status, fail_step, tb_text = "failed", k, _traceback_text(exc)
                if isinstance(exc, StepTimeout):
                    reason = _timeout_reason(
                        time.perf_counter() >= deadline_at, step_budget_s, deadline_s
                    )
                else:
                    reason = _raised("step", exc, controller)
                break
            log_compute(elapsed)
            # the common case inline (a float (3,) array); anything else is checked in full
            if tau.__class__ is ndarray and tau.shape == shape3 and tau.dtype == f64:
                cmd = tau.tolist()
                if not (isfinite(cmd[0]) and isfinite(cmd[1]) and isfinite(cmd[2])):
                    cmd = f"step returned a non-finite command {cmd}"
            else:
                cmd = _command_floats(tau)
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
                    status, fail_step, tb_text = "failed", k, _traceback_text(exc)
                    reason = _raised("estimate()", exc, controller)
                    break
            # the true world's step (step_core.advance), logged as fresh lists
            prev_nu = nu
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
        reason = _timeout_reason(True, step_budget_s, deadline_s)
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
    eta_hat, v_hat, bad = _estimates(est, done)
    if bad is not None:
        (fail_step, reason), status, tb_text = bad, "failed", ""
        done = fail_step
        eta_hat, v_hat = eta_hat[:done], v_hat[:done]
    info_fn = getattr(controller, "info", None)
    info: dict[str, float] = {}
    if info_fn is not None and n_run:
        bad_info = ""
        try:
            info, bad_info = _info_floats(info_fn())
        except BaseException as exc:  # noqa: BLE001 - a broken info() fails its run, as documented
            if isinstance(exc, KeyboardInterrupt) and is_user_interrupt():
                raise
            info, bad_info = {}, _raised("info()", exc, controller)
            if status == "ok":
                tb_text = _traceback_text(exc)
        if bad_info and status == "ok":
            status, fail_step, reason = "failed", done, bad_info
    return Trace(
        t=t[: done + 1].copy(),
        eta=_rows(eta_log[: done + 1]),
        nu=_rows(nu_log[: done + 1]),
        eta_r=pos_r[: done + 1].copy(),
        v_r=vel_r[: done + 1].copy(),
        tau=_rows(tau_log[:done]),
        z=_rows(z_log[:done]),
        compute_ns=np.array(compute[:done], dtype=np.int64),
        eta_hat=eta_hat,
        v_hat=v_hat,
        scenario=scenario.name,
        scenario_digest=scenario.digest(),
        controller=name,
        controller_options=_options_of(controller),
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


class _BadDeclaration(Exception):
    """A controller attribute the runner reads (tau_limit, decision_period) is unusable."""


def _declared(controller: Any) -> tuple[float, int]:
    """The controller's declared thrust limit and decision period, checked after reset."""
    limit = getattr(controller, "tau_limit", math.inf)
    if isinstance(limit, bool) or not isinstance(limit, (int, float, np.integer, np.floating)):
        raise _BadDeclaration(f"tau_limit={limit!r}: must be a number > 0 (inf: no limit)")
    if not float(limit) > 0:
        raise _BadDeclaration(f"tau_limit={limit!r}: must be a number > 0 (inf: no limit)")
    return float(limit), declared_period(controller)


def declared_period(controller: Any) -> int:
    """`decision_period` (1 when absent or None); 0, a fraction or text is refused: the
    compute-time statistics would silently count every step."""
    period = getattr(controller, "decision_period", None)
    if period is None:
        return 1
    if isinstance(period, bool) or not isinstance(period, (int, np.integer)) or period < 1:
        raise _BadDeclaration(f"decision_period={period!r}: must be an integer >= 1")
    return int(period)


def declared_needs(controller: Any) -> tuple[bool, bool]:
    """(needs_oracle, needs_nominal_model), each True or False (absent: False). Anything else
    is refused: `needs_oracle = "no"` would otherwise read as true."""
    flags = []
    for attr in ("needs_oracle", "needs_nominal_model"):
        value = getattr(controller, attr, False)
        if not isinstance(value, (bool, np.bool_)):
            raise _BadDeclaration(f"{attr}={value!r}: must be True or False")
        flags.append(bool(value))
    return flags[0], flags[1]


def _info_floats(info: Any) -> tuple[dict[str, float], str]:
    """info()'s result as {str: float}, or {} and why it is not a dict of real numbers."""
    if not isinstance(info, dict):
        return {}, f"info() returned {type(info).__name__}, not a dict of numbers"
    out = {}
    for key, val in info.items():
        bad = isinstance(val, (str, bytes, complex, np.complexfloating))
        try:
            out[str(key)] = math.nan if bad else float(val)
        except (TypeError, ValueError):
            bad = True
        if bad:
            return {}, f"info() value {key!r}={_describe(val)} is not a real number"
    return out, ""


def _timeout_reason(deadline_hit: bool, budget_s: float | None, deadline_s: float | None) -> str:
    if deadline_hit and deadline_s is not None:
        return f"the run did not finish within its deadline {deadline_s:g} s (stopped)"
    ms = f"{budget_s * 1e3:g} ms"
    return f"step had not returned after {ms}, over the budget {ms} (stopped)"


def _raised(what: str, exc: BaseException, controller: Any) -> str:
    """'<what> raised Type: message (file.py, line N)': the deepest frame in the controller's
    own file, else the deepest frame of all (where it was raised)."""
    frames = traceback.extract_tb(exc.__traceback__)[1:]  # the first frame is the runner's
    try:
        own = Path(inspect.getsourcefile(type(controller)) or "").resolve()
    except TypeError:
        own = None
    mine = [f for f in frames if own is not None and Path(f.filename).resolve() == own]
    where = (mine or frames)[-1:] if frames else []
    at = f" ({Path(where[0].filename).name}, line {where[0].lineno})" if where else ""
    text = str(exc) if not isinstance(exc, SystemExit) else f"exit status {exc.code!r}"
    return f"{what} raised {type(exc).__name__}{': ' + text if text else ''}{at}"


def _traceback_text(exc: BaseException) -> str:
    return "".join(traceback.format_exception(type(exc), exc, exc.__traceback__))


def _estimates(est: list, done: int) -> tuple[np.ndarray, np.ndarray, tuple[int, str] | None]:
    """eta_hat, v_hat as (m, 3) float arrays, and (first bad step, reason) if an estimate is
    not a pair of 3 real numbers (the arrays are then valid up to that step)."""
    if not est:
        nan = np.full((done, 3), np.nan)
        return nan, nan, None
    try:
        if not all(isinstance(e, (tuple, list)) and len(e) == 2 for e in est):
            raise ValueError("not a pair")
        eta_hat, v_hat = _real_rows([e[0] for e in est]), _real_rows([e[1] for e in est])
    except Exception:  # noqa: BLE001 - find the first bad one (slow path, failures only)
        pass
    else:
        return eta_hat, v_hat, None
    for j, e in enumerate(est):
        try:
            _estimate_pair(e)
        except Exception as exc:  # noqa: BLE001
            good = est[:j]
            rows = (_real_rows([g[0] for g in good]), _real_rows([g[1] for g in good]))
            return *rows, (j, f"estimate() returned {_describe(e)}: {exc}")
    raise AssertionError("unreachable: some estimate failed to convert")


def _estimate_pair(e: Any) -> None:
    """Raises unless `e` is (eta_hat, v_hat): a tuple or list of two arrays of 3 numbers."""
    if not isinstance(e, (tuple, list)) or len(e) != 2:
        raise ValueError("expected a pair (eta_hat, v_hat), each 3 real numbers")
    _real_rows([e[0]]), _real_rows([e[1]])


def _real_rows(rows: list) -> np.ndarray:
    if not rows:
        return np.zeros((0, 3))
    if any(isinstance(r, np.ma.MaskedArray) and np.ma.is_masked(r) for r in rows):
        raise ValueError("masked entries are not numbers")
    arr = np.array(rows)
    if arr.dtype.kind not in "fiu" or arr.shape != (len(rows), 3):
        raise ValueError("expected (eta_hat, v_hat), each 3 real numbers")
    return arr.astype(float).reshape(len(rows), 3)


def _describe(value: Any) -> str:
    text = repr(value)
    return text if len(text) <= 80 else text[:77] + "..."


def _rows(rows: list) -> np.ndarray:
    """The loop's lists of 3 floats as a float (m, 3) array (also for m = 0); read as one flat
    stream, which is several times cheaper than np.array on a list of lists."""
    return np.fromiter(chain.from_iterable(rows), float, 3 * len(rows)).reshape(len(rows), 3)


def _command_floats(tau: Any) -> list[float] | str:
    """tau as 3 finite floats, or the problem in words (wrong type, shape or non-finite)."""
    if isinstance(tau, np.ma.MaskedArray):
        if np.ma.is_masked(tau):
            return "step returned a masked array with masked entries, not 3 real forces"
        tau = np.asarray(tau.data)
    if tau.__class__ is np.ndarray and tau.shape == (3,) and tau.dtype.kind == "f":
        values = tau.tolist()
    else:
        try:
            arr = np.asarray(tau)
        except Exception:  # noqa: BLE001 - whatever it is, it is not 3 forces
            return f"step returned {type(tau).__name__}, not an array of 3 forces"
        if arr.dtype.kind not in "fiu":
            kind = "complex numbers" if arr.dtype.kind == "c" else f"dtype {arr.dtype}"
            return f"step returned {type(tau).__name__} of {kind}, not 3 real forces"
        if arr.shape != (3,):
            return f"step returned shape {arr.shape}, expected (3,)"
        values = np.asarray(arr, dtype=float).view(np.ndarray).tolist()
    a, b, c = values
    if not (math.isfinite(a) and math.isfinite(b) and math.isfinite(c)):
        return f"step returned a non-finite command {values}"
    return [float(a), float(b), float(c)]
