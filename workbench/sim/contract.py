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
  step-time      the median compute time of a decision step below the sampling time T (a command
                 is due within one control period, also for an MPC that decides every Ts); the
                 percentiles are printed, a p99 over T noted (a busy machine preempts a few steps)

The parts: the checks in contract_checks.py, the deadline and the result type in
contract_watch.py, the wrappers and the comparison of runs in contract_runs.py, the state a
run may not leave behind in contract_state.py. Nothing here prints; the CLI does. The
comparisons are on the commands tau, which is what a controller contributes to a run. Each
check runs on the default DURATION, the paper's transient (paper case 1's steady-state window
starts there), so a law that goes wrong after a few seconds fails `shape` there.

One cause, one FAIL: a check whose comparison a failed check makes meaningless is not run but
listed as not checked (`SKIP name: ...`, naming the check it waits for): every comparison
needs `determinism`, which needs `module-state`; a comparison needs a reference run with at
least one command (a law that returns a wrong shape or type from its first step fails `shape`
alone, and every comparison says so); `step-time` needs a reference run that ends ok.
`scope(...)` says what no check covers.

A deadline (`iter_checks(..., Watch(deadline_s))`) bounds all the checks together: every
construction, reset and step is stopped by SIGALRM once it is spent, and the last line is
`FAIL deadline` naming where the controller hung (construction, reset or step k, and during
which check); no check runs after it. `Watch.on_phase` is told where the controller is before
each call, so a supervising process that has to kill a controller no signal reaches can still
say where it was (workbench.cli.check_controller runs the checks in a child process).
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from typing import Any

from workbench.sim.contract_checks import (
    check_class_state,
    check_declared,
    check_determinism,
    check_module_state,
    check_reset,
    check_shape,
    check_step_time,
    check_wall_clock,
)
from workbench.sim.contract_runs import difference
from workbench.sim.contract_watch import (
    DURATION,
    SEED_A,
    SEED_B,
    Check,
    Hung,
    Watch,
    hung_reason,
    short_scenario,
    track_reset,
)
from workbench.sim.scenario import Scenario
from workbench.sim.trace import Trace

__all__ = [
    "CHECKS",
    "DURATION",
    "NEEDS",
    "Check",
    "Hung",
    "Watch",
    "check_class_state",
    "check_controller",
    "check_declared",
    "check_determinism",
    "check_module_state",
    "check_reset",
    "check_shape",
    "check_step_time",
    "check_wall_clock",
    "difference",
    "hung_reason",
    "iter_checks",
    "scope",
    "short_scenario",
    "track_reset",
]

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


def scope(duration: float) -> str:
    """What no check covers, for the summary: a pass says nothing about these."""
    return (
        f"the checks do not cover: runs longer than {duration:g} s, scenarios other than paper "
        f"cases 1-3 and noise-free, seeds other than {SEED_A} and {SEED_B}, a batch version "
        "(reset_batch/step_batch), state kept in modules other than the controller's own"
    )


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
            elif name in NEEDS and refs[0].n_done == 0:
                check = Check(name, False, "no command to compare: the reference run "
                              f"{refs[0].status} at its first step (see shape: "
                              f"{refs[0].reason})", skipped=True)  # fmt: skip
            elif name == "step-time" and refs[0].status != "ok":
                check = Check(name, False, "no reference run that ends ok to time (see shape: "
                              f"{refs[0].status}: {refs[0].reason})", skipped=True)  # fmt: skip
            else:
                check = fn() if name in ("shape", "step-time") else _guard(name, fn)
            done[name] = check
            yield check
    except Hung as hung:
        yield Check("deadline", False, hung_reason(hung.where, watch.check, watch.deadline_s))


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
