"""The controller contract, checked on short runs before a controller goes into a long study.

`check_controller(factory)` runs each check and returns one `Check` per line of
`python -m workbench check-controller SPEC`. `factory()` must return a fresh instance.

  shape          every noise case (paper 1-3 and noise-free): the run ends `ok` (a (3,) array of
                 finite forces each step, no exception)
  module-state   a run leaves the variables of the controller's modules and the global random
                 states (numpy.random, random) as it found them: nothing is kept between runs
                 outside the instance, and every draw comes from ctx.rng
  determinism    two fresh instances, same seed: identical commands, bit for bit
  reset          one instance run twice (seeds a, b) equals two fresh runs: reset clears history
  class-state    two instances stepped in turn (one closed loop on seed a, one replaying the
                 observations of seed b) equal two separate runs: nothing is kept on the class
  wall-clock     the same run with the controller paused before some steps gives the same
                 commands: they do not depend on the wall clock (nor on the machine's speed)
  oracle         its commands depend on obs.oracle_v_prev exactly when it declares needs_oracle
  nominal-model  its commands depend on ctx.nominal exactly when it declares needs_nominal_model
  step-time      compute-time percentiles of a decision step below the sampling time T (a command
                 is due within one control period, also for an MPC that decides every Ts)

Nothing here prints; the CLI does. The comparisons are on the commands tau, which is what a
controller contributes to a run. Each check runs on the default DURATION, the paper's
transient (paper case 1's steady-state window starts there), so a law that goes wrong after a
few seconds fails `shape` there.

One cause, one FAIL: a check whose comparison a failed check makes meaningless is not run but
listed as not checked (`SKIP name: ...`, naming the check it waits for): every comparison
needs `determinism`, which needs `module-state`; `step-time` needs a reference run that ends
ok. `scope(...)` says what no check covers.

A deadline (`iter_checks(..., Watch(deadline_s))`) bounds all the checks together: every
construction, reset and step is stopped by SIGALRM once it is spent, and the last line is
`FAIL deadline` naming where the controller hung (construction, reset or step k, and during
which check); no check runs after it. `Watch.on_phase` is told where the controller is before
each call, so a supervising process that has to kill a controller no signal reaches can still
say where it was (workbench.cli.check_controller runs the checks in a child process).
"""

from __future__ import annotations

import copy
import dataclasses
import hashlib
import math
import pickle
import random
import sys
import time
import types
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from workbench.sim.interrupts import StepTimeout, time_limit
from workbench.sim.metrics import decision_compute_ns
from workbench.sim.runner import run
from workbench.sim.scenario import Scenario, builtin_scenario
from workbench.sim.trace import Trace

CHECKS = (
    "shape",
    "module-state",
    "determinism",
    "reset",
    "class-state",
    "wall-clock",
    "oracle",
    "nominal-model",
    "step-time",
)
# what a check needs to have passed for its comparison to mean anything (module doc)
NEEDS = {
    "determinism": "module-state",
    **{c: "determinism" for c in ("reset", "class-state", "wall-clock", "oracle", "nominal-model")},
}
SEED_A, SEED_B = 1, 2
# s per check run: the paper's transient (where paper case 1's steady-state window starts)
DURATION = builtin_scenario("paper-case1").steady_start
# the wall-clock check pauses (fraction of the run, seconds) before step max(1, fraction n)
PAUSES_S = ((0.0, 0.01), (0.5, 0.5))
PROBE_SEED = 20_211_021  # the global generators are set to this seed's state for one run


@dataclass(frozen=True)
class Check:
    name: str
    ok: bool
    reason: str = ""
    detail: str = ""  # printed after PASS (e.g. the measured step times)
    skipped: bool = False  # not run: another check's failure makes it meaningless (reason)

    def line(self) -> str:
        if self.skipped:
            return f"SKIP {self.name}: not checked: {self.reason}"
        if self.ok:
            return f"PASS {self.name}" + (f" ({self.detail})" if self.detail else "")
        return f"FAIL {self.name}: {self.reason}"


def scope(duration: float) -> str:
    """What no check covers, for the summary: a pass says nothing about these."""
    return (
        f"the checks do not cover: runs longer than {duration:g} s, scenarios other than paper "
        f"cases 1-3 and noise-free, seeds other than {SEED_A} and {SEED_B}, a batch version "
        "(reset_batch/step_batch), state kept in modules other than the controller's own"
    )


def short_scenario(case: int | None = 1, duration: float = DURATION) -> Scenario:
    """A built-in paper case (or noise-free) cut to `duration` seconds."""
    base = builtin_scenario("noise-free" if case is None else f"paper-case{case}")
    return base.with_(duration=duration, steady_start=duration / 2)


class Hung(BaseException):
    """The controller was still in a call when the deadline was spent. A BaseException, so
    that a check's own `except Exception` does not take it for the controller's error."""

    def __init__(self, where: str) -> None:
        super().__init__(where)
        self.where = where


@dataclass
class Watch:
    """The deadline of a whole contract check, and where the controller is (module doc)."""

    deadline_s: float | None = None
    on_phase: Callable[[str], None] | None = None
    check: str = ""  # the check running now, for the messages
    start: float = field(default_factory=time.perf_counter)

    def left(self) -> float | None:
        """Seconds left (None: no deadline)."""
        return None if self.deadline_s is None else self._end() - time.perf_counter()

    def _end(self) -> float:
        return self.start + (self.deadline_s if self.deadline_s is not None else float("inf"))

    def tell(self, where: str) -> None:
        if self.on_phase is not None:
            self.on_phase(f"{where} during {self.check}" if self.check else where)

    def build(self, factory: Callable[[], Any]) -> Any:
        """factory(), stopped (Hung) if it is still constructing at the deadline."""
        self.tell("construction")
        try:
            with time_limit(self._left_now("construction")):
                return factory()
        except StepTimeout:
            raise Hung("construction") from None

    def run(self, scenario: Scenario, controller: Any, seed: int) -> Trace:
        """One run, stopped (Hung: in reset, or in step k) if it is going at the deadline."""
        state = {"reset_done": False}

        def after_reset() -> None:
            state["reset_done"] = True
            self.tell("a step")

        self.tell("reset")
        tracked = track_reset(controller, after_reset)
        self._left_now("reset")
        trace = run(
            scenario, controller, seed=seed, deadline_s=self.deadline_s, deadline_start=self.start
        )
        if trace.status == "failed" and time.perf_counter() >= self._end():
            if tracked and not state["reset_done"]:
                raise Hung("reset")
            k = trace.fail_step or 0
            raise Hung(
                ("" if tracked or k else "reset or ") + f"step {k} (t = {k * scenario.T:g} s)"
            )
        return trace

    def _left_now(self, where: str) -> float | None:
        left = self.left()
        if left is not None and left <= 0:
            raise Hung(where)
        return left


def track_reset(controller: Any, after: Callable[[], None]) -> bool:
    """Have `after()` called when the instance's reset returns (an instance attribute, so the
    class and the step are untouched: no cost per step). False if the object refuses it."""
    reset = controller.reset
    inner = getattr(reset, "__wrapped__", reset)

    def tracked(ctx: Any) -> Any:
        out = inner(ctx)
        after()
        return out

    tracked.__wrapped__ = inner  # type: ignore[attr-defined]
    try:
        controller.reset = tracked
    except (AttributeError, TypeError):  # __slots__, a read-only attribute, ...
        return False
    return True


def check_controller(
    factory: Callable[[], Any], scenario: Scenario | None = None, deadline_s: float | None = None
) -> list[Check]:
    """Every check of the contract on `factory`'s controller (module doc)."""
    return list(iter_checks(factory, scenario, Watch(deadline_s)))


def iter_checks(
    factory: Callable[[], Any], scenario: Scenario | None = None, watch: Watch | None = None
) -> Iterator[Check]:
    """The checks one by one, as each finishes; if the deadline is spent, a last `deadline`
    check that fails naming where the controller hung (module doc)."""
    scenario = short_scenario() if scenario is None else scenario
    watch = Watch() if watch is None else watch

    def make() -> Any:
        return watch.build(factory)

    again: list[Trace] = []  # the module-state check's run: determinism compares it
    steps: list[tuple[str, Callable[[], Check]]] = [
        ("shape", lambda: check_shape(make, scenario.duration, watch)),
        ("module-state", lambda: check_module_state(make, scenario, watch, again)),
        ("determinism", lambda: check_determinism(make, scenario, refs[0], watch, again)),
        ("reset", lambda: check_reset(make, scenario, *refs, watch)),
        ("class-state", lambda: check_class_state(make, scenario, *refs, watch)),
        ("wall-clock", lambda: check_wall_clock(make, scenario, refs[0], watch)),
        ("oracle", lambda: check_declared(make, scenario, "oracle", watch)),
        ("nominal-model", lambda: check_declared(make, scenario, "nominal", watch)),
        ("step-time", lambda: check_step_time(refs[0], scenario)),
    ]
    try:
        watch.check = "the reference runs"
        refs = (watch.run(scenario, make(), SEED_A), watch.run(scenario, make(), SEED_B))
        done: dict[str, Check] = {}
        for name, fn in steps:
            watch.check = name
            waits = _waits_for(name, done)
            if waits is not None:
                check = Check(name, False, f"{waits} failed, so this comparison would mean "
                              f"nothing; fix {waits} first", skipped=True)  # fmt: skip
            elif name == "step-time" and refs[0].status != "ok":
                check = Check(name, False, "no reference run that ends ok to time (see shape: "
                              f"{refs[0].status}: {refs[0].reason})", skipped=True)  # fmt: skip
            else:
                check = fn() if name in ("shape", "step-time") else _guard(name, fn)
            done[name] = check
            yield check
    except Hung as hung:
        yield Check("deadline", False, hung_reason(hung.where, watch.check, watch.deadline_s))


def hung_reason(where: str, during: str, deadline_s: float | None, killed: bool = False) -> str:
    """The reason of the `deadline` line: where it hung, during which check (may be ''), and
    how it was stopped (its own timer, or `killed` with its process by a supervisor)."""
    limit = "" if deadline_s is None else f" {deadline_s:g} s"
    during = f" during {during}" if during else ""
    how = (
        " and did not respond to the stop signal (stuck in compiled code?), so its process "
        "was killed"
        if killed
        else " (stopped)"
    )
    return (
        f"the controller hung in {where}{during}: it had not returned when the deadline"
        f"{limit} was spent{how}; no further check was run"
    )


def _waits_for(name: str, done: dict[str, Check]) -> str | None:
    """The check this one needs (directly, or through checks that were skipped) that failed:
    the one cause to fix, or None."""
    need = NEEDS.get(name)
    while need is not None:
        if need in done and not done[need].ok and not done[need].skipped:
            return need
        need = NEEDS.get(need)
    return None


def _guard(name: str, fn: Callable[[], Check]) -> Check:
    """A check whose own machinery hits the controller's exception fails, with the reason."""
    try:
        return fn()
    except Exception as exc:  # noqa: BLE001 - the controller's problem, reported in one line
        return Check(name, False, f"{type(exc).__name__}: {exc}")


# --- the checks -----------------------------------------------------------------------------------


def check_shape(
    factory: Callable[[], Any], duration: float = DURATION, watch: Watch | None = None
) -> Check:
    watch = Watch() if watch is None else watch
    for case in (1, 2, 3, None):
        trace = watch.run(short_scenario(case, duration), factory(), SEED_A)
        if trace.status != "ok":
            where = "noise-free" if case is None else f"noise case {case}"
            at = f" at t = {trace.fail_time:g} s" if trace.fail_time is not None else ""
            return Check("shape", False, f"{where}: {trace.status}{at}: {trace.reason}")
    return Check("shape", True, detail="noise cases 1, 2, 3 and noise-free")


def check_module_state(
    factory: Callable[[], Any],
    scenario: Scenario,
    watch: Watch | None = None,
    keep: list[Trace] | None = None,
) -> Check:
    """A fresh instance's run (seed a, after the reference runs filled any cache) must leave
    the variables of the modules that define its class, and the global random states, as they
    were. The run is appended to `keep` (determinism compares it with the reference)."""
    ctrl = factory()
    modules = _own_modules(ctrl)
    saved = np.random.get_state(), random.getstate()
    np.random.seed(PROBE_SEED)  # a state no run leaves behind: a reseed in reset shows too
    random.seed(PROBE_SEED)
    before, rng_before = _module_state(modules), _global_rng_state()
    try:
        trace = (watch or Watch()).run(scenario, ctrl, SEED_A)
        rng_after = _global_rng_state()
    finally:
        np.random.set_state(saved[0])
        random.setstate(saved[1])
    if keep is not None:
        keep.append(trace)
    after = _module_state(modules)
    changed = [k for k in set(before) | set(after) if before.get(k) != after.get(k)]
    if changed:
        names = ", ".join(sorted(changed)[:5])
        return Check(
            "module-state",
            False,
            f"a run changed module-level state: {names} (kept between runs outside the "
            "instance, so a run depends on the runs before it in the same process); keep it "
            "on the instance and set it in reset",
        )
    moved = [name for name, state in rng_after.items() if rng_before[name] != state]
    if moved:
        return Check(
            "module-state",
            False,
            f"a run draws from the global random state ({', '.join(moved)}), which no seed "
            "controls: draw from ctx.rng, the controller's own seeded stream",
        )
    shown = ", ".join(_label(m) for m in modules) or "none"
    return Check("module-state", True, detail=f"{shown}; numpy.random, random")


def _own_modules(controller: Any) -> list[types.ModuleType]:
    """The modules that define the controller's class and its bases (not builtins)."""
    out: list[types.ModuleType] = []
    for cls in type(controller).__mro__:
        module = sys.modules.get(cls.__module__)
        if module is not None and cls.__module__ != "builtins" and module not in out:
            out.append(module)
    return out


def _module_state(modules: list[types.ModuleType]) -> dict[str, str]:
    """A fingerprint of each plain variable of the modules (not functions, classes, modules
    or other callables, whose state is code): its pickled bytes' digest, else its repr."""
    out: dict[str, str] = {}
    for module in modules:
        for name, value in list(vars(module).items()):
            if name.startswith("__") or callable(value) or isinstance(value, types.ModuleType):
                continue
            try:
                text = hashlib.sha256(pickle.dumps(value, protocol=4)).hexdigest()
            except Exception:  # noqa: BLE001 - not picklable: its repr stands for it
                text = repr(value)
            out[f"{name} in {_label(module)}"] = text
    return out


def _label(module: types.ModuleType) -> str:
    """A module as the user knows it: its file for a controller file, else its name."""
    path = getattr(module, "__file__", None)
    if module.__name__.startswith("_auv_controller_") and path:
        return Path(path).name
    return module.__name__


def _global_rng_state() -> dict[str, bytes]:
    """The states of the process's global random generators."""
    return {
        "numpy.random": pickle.dumps(np.random.get_state(legacy=False)),
        "random": pickle.dumps(random.getstate()),
    }


def check_wall_clock(
    factory: Callable[[], Any], scenario: Scenario, ref_a: Trace, watch: Watch | None = None
) -> Check:
    """Seed a again, the controller paused (outside its own code) before a few steps."""
    n = max(1, ref_a.n_done)
    pauses = {max(1, int(fraction * n)): s for fraction, s in PAUSES_S}
    paused = (watch or Watch()).run(scenario, _Paused(factory(), pauses), SEED_A)
    diff = difference(ref_a, paused)
    if diff:
        when = ", ".join(f"{s:g} s before step {k}" for k, s in sorted(pauses.items()))
        return Check(
            "wall-clock",
            False,
            f"its commands change when it is paused ({when}): they depend on the wall clock, "
            f"so results would depend on the machine's speed and load: {diff}",
        )
    return Check("wall-clock", True)


def check_determinism(
    factory: Callable[[], Any],
    scenario: Scenario,
    ref_a: Trace,
    watch: Watch | None = None,
    runs: list[Trace] | None = None,
) -> Check:
    """A second fresh instance on seed a (the module-state check's run, when it made one)."""
    again = runs[0] if runs else (watch or Watch()).run(scenario, factory(), SEED_A)
    diff = difference(ref_a, again)
    if diff:
        return Check("determinism", False, f"two fresh instances, seed {SEED_A}: {diff}")
    return Check("determinism", True)


def check_reset(
    factory: Callable[[], Any],
    scenario: Scenario,
    ref_a: Trace,
    ref_b: Trace,
    watch: Watch | None = None,
) -> Check:
    watch = Watch() if watch is None else watch
    ctrl = factory()
    first = watch.run(scenario, ctrl, SEED_A)
    second = watch.run(scenario, ctrl, SEED_B)
    for label, got, want in (("first", first, ref_a), ("second", second, ref_b)):
        diff = difference(want, got)
        if diff:
            why = "reset does not clear history" if label == "second" else "not reproducible"
            return Check(
                "reset", False, f"{why}: {label} run on one instance vs a fresh one: {diff}"
            )
    return Check("reset", True)


def check_class_state(
    factory: Callable[[], Any],
    scenario: Scenario,
    ref_a: Trace,
    ref_b: Trace,
    watch: Watch | None = None,
) -> Check:
    watch = Watch() if watch is None else watch
    recorder = _Recorder(factory())
    recorded = watch.run(scenario, recorder, SEED_B)
    diff = difference(ref_b, recorded)
    if diff:
        return Check("class-state", False, f"a recorded run differs from a plain one: {diff}")
    pair = _Interleaved(factory(), factory(), recorder, len(ref_b.tau))
    interleaved = watch.run(scenario, pair, SEED_A)
    diff_a = difference(ref_a, interleaved)
    taus_b = np.array(pair.taus_b, float).reshape(-1, 3)
    m = min(len(taus_b), len(ref_b.tau))  # b is stepped only while instance a runs
    diff_b = _tau_difference(ref_b.tau[:m], taus_b[:m], scenario.T)
    if diff_a or diff_b:
        which = f"instance 1 (seed {SEED_A}): {diff_a}" if diff_a else ""
        which = which or f"instance 2 (seed {SEED_B}): {diff_b}"
        return Check(
            "class-state",
            False,
            "two instances stepped in turn differ from separate runs, so state is shared "
            f"(kept on the class or module?): {which}",
        )
    return Check("class-state", True)


def check_declared(
    factory: Callable[[], Any], scenario: Scenario, what: str, watch: Watch | None = None
) -> Check:
    """Run twice with the information given and withheld; compare with the declaration."""
    watch = Watch() if watch is None else watch
    name, flag, where = {
        "oracle": ("oracle", "needs_oracle", "obs.oracle_v_prev"),
        "nominal": ("nominal-model", "needs_nominal_model", "ctx.nominal"),
    }[what]
    declared = getattr(factory(), flag, False)
    if not isinstance(declared, (bool, np.bool_)):
        why = f"{flag}={declared!r} is not True or False, so no run gets that far (see shape)"
        return Check(name, False, why, skipped=True)
    declared = bool(declared)
    given = watch.run(scenario, _Withholding(factory(), what, withhold=False), SEED_A)
    withheld = watch.run(scenario, _Withholding(factory(), what, withhold=True), SEED_A)
    uses = bool(difference(given, withheld))
    if uses and not declared:
        return Check(
            name,
            False,
            f"its commands change when {where} is given, but it does not declare "
            f"{flag} = True (results would not be labelled)",
        )
    if declared and not uses:
        return Check(
            name,
            False,
            f"declares {flag} = True, but its commands do not depend on {where} "
            "(results would be labelled for nothing)",
        )
    return Check(name, True, detail=f"{flag} = {declared}")


def check_step_time(ref: Trace, scenario: Scenario) -> Check:
    ns = decision_compute_ns(ref)
    period = scenario.T  # a decision's deadline: the command is due this control step
    if ref.status != "ok" or len(ns) == 0:
        return Check("step-time", False, f"no complete run to time ({ref.status}: {ref.reason})")
    p50, p95, p99 = (float(np.percentile(ns, q)) / 1e3 for q in (50, 95, 99))
    worst = float(ns.max()) / 1e3
    text = (
        f"p50 {p50:.1f} us, p95 {p95:.1f} us, p99 {p99:.1f} us, max {worst:.1f} us "
        f"of a decision step against the sampling time T = {period * 1e6:.0f} us"
    )
    if p99 > period * 1e6:
        return Check("step-time", False, f"p99 over the sampling time T: {text}")
    return Check("step-time", True, detail=text)


# --- comparing runs -------------------------------------------------------------------------------


def difference(want: Trace, got: Trace) -> str:
    """'' if the two runs gave the same status and commands bit for bit, else the first change."""
    if want.status != got.status:
        return f"status {want.status} vs {got.status} ({got.reason or want.reason})"
    return _tau_difference(want.tau, got.tau, want.T)


def _tau_difference(want: np.ndarray, got: np.ndarray, T: float) -> str:
    if want.shape != got.shape:
        return f"{len(want)} vs {len(got)} commands"
    same = (want == got) | (np.isnan(want) & np.isnan(got))
    if same.all():
        return ""
    k = int(np.argmax(~same.all(axis=1)))
    return f"commands differ first at step {k} (t = {k * T:g} s): {want[k]} vs {got[k]}"


# --- wrappers the checks drive the controller through ---------------------------------------------


class _Wrapper:
    """Forwards the declarations the runner reads (as declared: the runner checks them) and
    the optional members it calls (`estimate`, `info`), so a run through a wrapper fails or
    passes as the plain run does."""

    name = "contract-check"

    def __init__(self, inner: Any) -> None:
        self.inner = inner
        self.needs_oracle = getattr(inner, "needs_oracle", False)
        self.needs_nominal_model = getattr(inner, "needs_nominal_model", False)
        for member in ("estimate", "info"):
            if callable(getattr(inner, member, None)):
                setattr(self, member, getattr(inner, member))

    @property
    def tau_limit(self) -> Any:
        return getattr(self.inner, "tau_limit", math.inf)

    @property
    def decision_period(self) -> Any:
        return getattr(self.inner, "decision_period", None)


class _Recorder(_Wrapper):
    """Keeps the context (with an untouched copy of its random stream) and every observation."""

    def reset(self, ctx: Any) -> None:
        self.ctx = dataclasses.replace(ctx, rng=copy.deepcopy(ctx.rng))
        self.observations: list[Any] = []
        self.inner.reset(ctx)

    def step(self, obs: Any) -> Any:
        self.observations.append(obs)
        return self.inner.step(obs)


class _Interleaved(_Wrapper):
    """Instance a in the closed loop; after each of its steps, instance b takes one step of the
    recorded run (its own observations), so any state the two share changes their commands."""

    def __init__(self, a: Any, b: Any, recorded: _Recorder, n_b: int) -> None:
        super().__init__(a)
        self.b, self.recorded, self.n_b = b, recorded, n_b  # b's plain run gave n_b commands
        self.taus_b: list[np.ndarray] = []

    def reset(self, ctx: Any) -> None:
        self.inner.reset(ctx)
        rec = self.recorded.ctx
        self.b.reset(dataclasses.replace(rec, rng=copy.deepcopy(rec.rng)))

    def step(self, obs: Any) -> Any:
        tau = self.inner.step(obs)
        k = obs.k
        if k < min(self.n_b, len(self.recorded.observations)):
            self.taus_b.append(_as_command(self.b.step(self.recorded.observations[k])))
        return tau


def _as_command(tau: Any) -> np.ndarray:
    """A command as 3 floats for comparison; anything else (complex, text, a wrong shape) as
    NaN, which differs from the plain run's command (no casting, so no ComplexWarning)."""
    arr = np.asarray(tau)
    if arr.shape != (3,) or arr.dtype.kind not in "fiu":
        return np.full(3, np.nan)
    return arr.astype(float)


class _Paused(_Wrapper):
    """Sleeps before the steps named in `pauses` ({step: seconds}), outside the controller."""

    def __init__(self, inner: Any, pauses: dict[int, float]) -> None:
        super().__init__(inner)
        self.pauses = pauses

    def reset(self, ctx: Any) -> None:
        self.inner.reset(ctx)

    def step(self, obs: Any) -> Any:
        pause = self.pauses.get(obs.k)
        if pause:
            time.sleep(pause)
        return self.inner.step(obs)


class _Withholding(_Wrapper):
    """Asks the runner for the oracle / nominal model, then gives or withholds it."""

    def __init__(self, inner: Any, what: str, withhold: bool) -> None:
        super().__init__(inner)
        self.what, self.withhold = what, withhold
        if what == "oracle":
            self.needs_oracle = True
        else:
            self.needs_nominal_model = True

    def reset(self, ctx: Any) -> None:
        if self.what == "nominal" and self.withhold:
            ctx = dataclasses.replace(ctx, nominal=None)
        self.inner.reset(ctx)

    def step(self, obs: Any) -> Any:
        if self.what == "oracle" and self.withhold:
            obs = obs._replace(oracle_v_prev=None)
        return self.inner.step(obs)
