"""Comparing two runs of the contract checks (on their commands), and the wrappers the checks
drive a controller through (recording, interleaving, pausing, withholding information)."""

from __future__ import annotations

import copy
import dataclasses
import math
import time
from typing import Any

import numpy as np

from workbench.sim.trace import Trace


def difference(want: Trace, got: Trace) -> str:
    """'' if the two runs gave the same status and commands bit for bit, else the first change."""
    if want.status != got.status:
        return f"status {want.status} vs {got.status} ({got.reason or want.reason})"
    return tau_difference(want.tau, got.tau, want.T)


def tau_difference(want: np.ndarray, got: np.ndarray, T: float) -> str:
    if want.shape != got.shape:
        return f"{len(want)} vs {len(got)} commands"
    same = (want == got) | (np.isnan(want) & np.isnan(got))
    if same.all():
        return ""
    k = int(np.argmax(~same.all(axis=1)))
    return f"commands differ first at step {k} (t = {k * T:g} s): {want[k]} vs {got[k]}"


# --- wrappers the checks drive the controller through ---------------------------------------------


class Wrapper:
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


class Recorder(Wrapper):
    """Keeps the context (with an untouched copy of its random stream) and every observation."""

    def reset(self, ctx: Any) -> None:
        self.ctx = dataclasses.replace(ctx, rng=copy.deepcopy(ctx.rng))
        self.observations: list[Any] = []
        self.inner.reset(ctx)

    def step(self, obs: Any) -> Any:
        self.observations.append(obs)
        return self.inner.step(obs)


class Interleaved(Wrapper):
    """Instance a in the closed loop; after each of its steps, instance b takes one step of the
    recorded run (its own observations), so any state the two share changes their commands."""

    def __init__(self, a: Any, b: Any, recorded: Recorder, n_b: int) -> None:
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
            self.taus_b.append(as_command(self.b.step(self.recorded.observations[k])))
        return tau


def as_command(tau: Any) -> np.ndarray:
    """A command as 3 floats for comparison; anything else (complex, text, a wrong shape) as
    NaN, which differs from the plain run's command (no casting, so no ComplexWarning)."""
    arr = np.asarray(tau)
    if arr.shape != (3,) or arr.dtype.kind not in "fiu":
        return np.full(3, np.nan)
    return arr.astype(float)


class Paused(Wrapper):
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


class Withholding(Wrapper):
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
