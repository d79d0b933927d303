"""What the contract checks share: the result of one check, the seeds and run length, and the
deadline that bounds them all (`Watch`, with where the controller is when it hangs)."""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

from workbench.sim.interrupts import StepTimeout, time_limit
from workbench.sim.runner import run
from workbench.sim.scenario import Scenario, builtin_scenario
from workbench.sim.trace import Trace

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
