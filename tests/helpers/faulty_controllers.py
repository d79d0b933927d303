"""Fault-injection controllers for the reliability tests, loaded by path
(`--controller tests/helpers/faulty_controllers.py:RaiseAtStep`). Each is a plain PD law in
force units that misbehaves at step FAIL_STEP in one specific way."""

from __future__ import annotations

import os
import sqlite3
import time
from pathlib import Path

import numpy as np

FAIL_STEP = 50
SLOW_S = 0.4  # seconds SlowStep sleeps at FAIL_STEP (tests use a 200 ms budget)


class _PD:
    name = "pd_base"

    def reset(self, ctx) -> None:
        self.kp, self.kd = np.asarray(ctx.kp, float), np.asarray(ctx.kd, float)
        self.T = ctx.T
        self.eta_hat = np.zeros(3)

    def law(self, obs) -> np.ndarray:
        tau = self.kp * (obs.eta_r - self.eta_hat) + self.kd * (obs.v_r - obs.z)
        self.eta_hat = self.eta_hat + self.T * obs.z
        return tau

    def step(self, obs) -> np.ndarray:
        return self.law(obs)


class RaiseAtStep(_PD):
    name = "raise_at_step"

    def step(self, obs):
        if obs.k == FAIL_STEP:
            raise RuntimeError("injected fault")
        return self.law(obs)


class NaNAtStep(_PD):
    name = "nan_at_step"

    def step(self, obs):
        tau = self.law(obs)
        return np.full(3, np.nan) if obs.k == FAIL_STEP else tau


class WrongShape(_PD):
    name = "wrong_shape"

    def step(self, obs):
        tau = self.law(obs)
        return tau[:2] if obs.k == FAIL_STEP else tau


class SlowStep(_PD):
    name = "slow_step"

    def step(self, obs):
        if obs.k == FAIL_STEP:
            time.sleep(SLOW_S)
        return self.law(obs)


EVIL = "<script>alert(1)</script>"


class ScriptError(_PD):
    """Fails with an error message that is an HTML injection attempt (the registry already
    refuses such a controller *name*; messages and options still reach the report)."""

    name = "script_error"

    def step(self, obs):
        if obs.k == FAIL_STEP:
            raise RuntimeError(EVIL)
        return self.law(obs)


class BrokenInit(_PD):
    name = "broken_init"

    def __init__(self, **options) -> None:
        raise ValueError("constructor exploded")


class ComplexStep(_PD):
    name = "complex_step"

    def step(self, obs):
        tau = self.law(obs)
        return tau + 1j if obs.k == FAIL_STEP else tau


class StringStep(_PD):
    name = "string_step"

    def step(self, obs):
        tau = self.law(obs)
        return np.array(["1", "2", "3"]) if obs.k == FAIL_STEP else tau


class EstimateRaises(_PD):
    name = "estimate_raises"

    def step(self, obs):
        self.k = obs.k
        return self.law(obs)

    def estimate(self):
        if self.k == FAIL_STEP:
            raise LookupError("no estimate today")
        return self.eta_hat, obs_free_velocity()


class EstimateWrongShape(_PD):
    name = "estimate_wrong_shape"

    def step(self, obs):
        self.k = obs.k
        return self.law(obs)

    def estimate(self):
        if self.k == FAIL_STEP:
            return self.eta_hat[:2], obs_free_velocity()
        return self.eta_hat, obs_free_velocity()


def obs_free_velocity() -> np.ndarray:
    return np.zeros(3)


class TextTauLimit(_PD):
    name = "text_tau_limit"
    tau_limit = "300 N"


class ExitInStep(_PD):
    name = "exit_in_step"

    def step(self, obs):
        if obs.k == FAIL_STEP:
            raise SystemExit(0)
        return self.law(obs)


class InterruptInStep(_PD):
    name = "interrupt_in_step"

    def step(self, obs):
        if obs.k == FAIL_STEP:
            raise KeyboardInterrupt
        return self.law(obs)


class HangStep(_PD):
    """A step that never returns (and swallows ordinary exceptions)."""

    name = "hang_step"

    def step(self, obs):
        if obs.k == FAIL_STEP and os.environ.get("HANG_MARKER"):  # tells a test "hanging now"
            Path(os.environ["HANG_MARKER"]).touch()
        while obs.k == FAIL_STEP:
            try:
                time.sleep(0.01)
            except Exception:  # noqa: BLE001, S112 - a controller that refuses to stop
                continue
        return self.law(obs)


class UnstoppableStep(_PD):
    """A step stuck where no Python signal handler runs (SIGALRM blocked, as inside a
    compiled solver that never returns)."""

    name = "unstoppable_step"

    def step(self, obs):
        if obs.k == FAIL_STEP:
            import signal

            signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGALRM})
            while True:
                time.sleep(0.05)
        return self.law(obs)


def _stored_runs(path: Path) -> int:
    """Finished runs in a results database (0 before it has any), read only."""
    try:
        db = sqlite3.connect(f"{path.resolve().as_uri()}?mode=ro", uri=True, timeout=30)
        try:
            return db.execute("SELECT count(*) FROM runs").fetchone()[0]
        finally:
            db.close()
    except sqlite3.Error:
        return 0


class GatedStep(_PD):
    """A plain PD law that, once the database GATE_DB holds GATE_RUNS finished runs, waits at
    FAIL_STEP until the file GATE_OPEN exists (at most GATE_WAIT_S), touching GATE_WAITING
    first. An interruption test then acts while the compare is certainly still running: its
    remaining gated runs cannot finish. Without GATE_OPEN set it never waits."""

    name = "gated_step"

    def step(self, obs):
        env = os.environ
        if obs.k == FAIL_STEP and env.get("GATE_OPEN"):
            done = _stored_runs(Path(env["GATE_DB"]))
            if done >= int(env["GATE_RUNS"]):
                Path(env["GATE_WAITING"]).touch()
                deadline = time.monotonic() + float(env.get("GATE_WAIT_S", "300"))
                while not Path(env["GATE_OPEN"]).exists() and time.monotonic() < deadline:
                    time.sleep(0.01)
        return self.law(obs)


class MaskedStep(_PD):
    """Returns a masked array; at FAIL_STEP one force is masked (not a number)."""

    name = "masked_step"

    def step(self, obs):
        tau = self.law(obs)
        return np.ma.masked_array(tau, mask=[False, obs.k == FAIL_STEP, False])


class EstimateSingleArray(_PD):
    """estimate() returns one array, not the pair (eta_hat, v_hat)."""

    name = "estimate_single_array"

    def estimate(self):
        return self.eta_hat


class EstimateTriple(_PD):
    name = "estimate_triple"

    def estimate(self):
        return self.eta_hat, obs_free_velocity(), 0.0


class InfoRaises(_PD):
    name = "info_raises"

    def info(self):
        raise RuntimeError("no counters")


class InfoList(_PD):
    name = "info_list"

    def info(self):
        return [1.0, 2.0]


class ZeroDecisionPeriod(_PD):
    name = "zero_decision_period"
    decision_period = 0


class TextNeedsOracle(_PD):
    name = "text_needs_oracle"
    needs_oracle = "no"


class Chatty(_PD):
    """Prints in every call (a debugging print left in), from Python and from C (descriptor 1)."""

    name = "chatty"

    def __init__(self) -> None:
        print("chatty: built")

    def reset(self, ctx) -> None:
        super().reset(ctx)
        os.write(1, b"chatty: reset\n")

    def step(self, obs):
        if obs.k < 3:
            print("chatty: step", obs.k)
        return self.law(obs)
