"""The contract's checks, one function each (the list and what each checks: contract.py)."""

from __future__ import annotations

import random
from collections.abc import Callable
from typing import Any

import numpy as np

from workbench.sim.contract_runs import (
    Interleaved,
    Paused,
    Recorder,
    Withholding,
    difference,
    tau_difference,
)
from workbench.sim.contract_state import global_rng_state, module_label, module_state, own_modules
from workbench.sim.contract_watch import (
    DURATION,
    PAUSES_S,
    PROBE_SEED,
    SEED_A,
    SEED_B,
    Check,
    Watch,
    short_scenario,
)
from workbench.sim.metrics import decision_compute_ns
from workbench.sim.scenario import Scenario
from workbench.sim.trace import Trace

# what a run that is not reproducible should change (determinism)
RNG_HINT = (
    "a run must follow from its seed: draw every random number from ctx.rng, the "
    "controller's own seeded stream, never from a generator of its own"
)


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
    modules = own_modules(ctrl)
    saved = np.random.get_state(), random.getstate()
    np.random.seed(PROBE_SEED)  # a state no run leaves behind: a reseed in reset shows too
    random.seed(PROBE_SEED)
    before, rng_before = module_state(modules), global_rng_state()
    try:
        trace = (watch or Watch()).run(scenario, ctrl, SEED_A)
        rng_after = global_rng_state()
    finally:
        np.random.set_state(saved[0])
        random.setstate(saved[1])
    if keep is not None:
        keep.append(trace)
    after = module_state(modules)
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
    shown = ", ".join(module_label(m) for m in modules) or "none"
    return Check("module-state", True, detail=f"{shown}; numpy.random, random")


def check_wall_clock(
    factory: Callable[[], Any], scenario: Scenario, ref_a: Trace, watch: Watch | None = None
) -> Check:
    """Seed a again, the controller paused (outside its own code) before a few steps."""
    n = max(1, ref_a.n_done)
    pauses = {max(1, int(fraction * n)): s for fraction, s in PAUSES_S}
    paused = (watch or Watch()).run(scenario, Paused(factory(), pauses), SEED_A)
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
        return Check(
            "determinism", False, f"two fresh instances, seed {SEED_A}: {diff}; {RNG_HINT}"
        )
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
    recorder = Recorder(factory())
    recorded = watch.run(scenario, recorder, SEED_B)
    diff = difference(ref_b, recorded)
    if diff:
        return Check("class-state", False, f"a recorded run differs from a plain one: {diff}")
    pair = Interleaved(factory(), factory(), recorder, len(ref_b.tau))
    interleaved = watch.run(scenario, pair, SEED_A)
    diff_a = difference(ref_a, interleaved)
    taus_b = np.array(pair.taus_b, float).reshape(-1, 3)
    m = min(len(taus_b), len(ref_b.tau))  # b is stepped only while instance a runs
    diff_b = tau_difference(ref_b.tau[:m], taus_b[:m], scenario.T)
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
    given = watch.run(scenario, Withholding(factory(), what, withhold=False), SEED_A)
    withheld = watch.run(scenario, Withholding(factory(), what, withhold=True), SEED_A)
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
    # the median decides: a busy machine preempts a few steps (p99 over T) without the law
    # being slow, while a law slower than T is slow on most of its decisions
    if p50 > period * 1e6:
        return Check("step-time", False, f"median over the sampling time T: {text}")
    if p99 > period * 1e6:
        text += " (p99 over T: some decisions missed it, on a busy machine perhaps its load)"
    return Check("step-time", True, detail=text)
