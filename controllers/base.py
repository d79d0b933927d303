"""The controller interface: what a control law may know, what it sees each step, what it returns.

Kept small on purpose so that a researcher can write a new controller in one file. A controller
never sees the true state of the vehicle: only what is in `ControlContext` (fixed for a run) and
in `Observation` (one control step). Everything here is plain numpy; controllers import only this
module, numpy and their own solver.

Units: SI throughout. Forces in N, positions in m (earth frame), velocities in m/s (body frame).
Vectors are shape (3,) for surge/sway/heave (x/y/z); the paper's scenarios hold heading.
"""

from __future__ import annotations

import dataclasses
import math
import typing
from dataclasses import dataclass, field
from typing import Any, NamedTuple, Protocol, runtime_checkable

import numpy as np

from controllers.renamed import current_options

AXES = ("x", "y", "z")


class ControllerError(Exception):
    """A controller or estimator was configured wrongly (a user error, shown without traceback)."""


@dataclass(frozen=True)
class NominalModel:
    """What a model-based controller believes about the vehicle, per axis (surge, sway, heave).

    It may be wrong on purpose (uncertainty studies): the runner builds it from the scenario's
    *nominal* parameters, never from the scaled plant.
    M_i dv_i/dt + (lin_i + quad_i |v_i|) v_i + restoring_i = tau_i.
    """

    mass: np.ndarray  # M incl. added mass, kg
    linear_drag: np.ndarray  # N s/m
    quadratic_drag: np.ndarray  # N s^2/m^2
    restoring: np.ndarray  # N, the g(eta) term on the left of eq. (1)


@dataclass(frozen=True)
class ControlContext:
    """Everything a controller may know for one run, handed to `reset`.

    The paper's laws use only `T`, `m_rb`, the gains, and (for the filter) `q`, `r`.
    `nominal` is None unless the controller declares `needs_nominal_model = True`.
    """

    T: float  # control sampling time, s
    m_rb: float  # known rigid-body mass, kg (M_RB = m_rb * I)
    kp: np.ndarray  # proportional gains, shape (3,)
    kd: np.ndarray  # derivative gains, shape (3,)
    q: np.ndarray  # process-noise variances the filter assumes, shape (3,)
    r: np.ndarray  # measurement-noise variances, shape (3,)
    tau_max: np.ndarray  # |tau_i| limit of the thrusters in N, inf if unlimited, shape (3,)
    psi_c: float  # commanded (held) heading, rad; J(psi_c) maps body to earth
    n_steps: int  # number of control steps in the run
    rng: np.random.Generator  # the controller's own random stream (e.g. the EnKF ensemble)
    nominal: NominalModel | None = None

    def rotation(self) -> np.ndarray:
        """J(psi_c) restricted to x, y, z: body-frame velocity -> earth-frame rate."""
        c, s = math.cos(self.psi_c), math.sin(self.psi_c)
        return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


class Observation(NamedTuple):
    """What a controller sees at control step k (t = kT). Immutable (a NamedTuple: cheap to build).

    `z` is the measured body velocity. The reference is given with one step of preview
    (k and k+1), earth frame. `oracle_v_prev` is the simulator's true velocity at step k-1 and
    is filled in only for controllers that declare `needs_oracle = True`; it is information a
    real vehicle does not have, and every result that used it is labelled so.
    `eta_fix` is a position fix (earth frame) when the scenario's position sensor gives one
    (scenario field `position`), taken `eta_fix_age` steps ago (0: at k; 1: at k-1); None when
    the position is never measured. A law turns it into its estimate with `DeadReckoning` (or
    `position_from_fix` on plain floats).
    """

    k: int
    t: float
    z: np.ndarray
    eta_r: np.ndarray
    v_r: np.ndarray
    a_r: np.ndarray
    eta_r_next: np.ndarray
    v_r_next: np.ndarray
    a_r_next: np.ndarray
    oracle_v_prev: np.ndarray | None = None
    eta_fix: np.ndarray | None = None
    eta_fix_age: int = 0


@runtime_checkable
class Controller(Protocol):
    """A control law (with whatever estimator it carries).

    Optional members the runner uses when present:
      - `needs_nominal_model: bool` -> ctx.nominal is filled in;
      - `needs_oracle: bool` -> obs.oracle_v_prev is filled in (labelled in every table);
      - `decision_period: int` -> the controller decides every that many steps (MPC), so compute
        time statistics use only those steps;
      - `estimate() -> (eta_hat, v_hat)` -> traced, what the controller believes;
      - `info() -> dict[str, float]` -> per-run counters (e.g. solver failures), into the metrics.
    """

    name: str

    def reset(self, ctx: ControlContext) -> None: ...

    def step(self, obs: Observation) -> np.ndarray: ...


@runtime_checkable
class Estimator(Protocol):
    """Velocity estimator: turns a measurement and the law's own prediction into v_hat(k).

    `prediction` is what the law expects the velocity to be at this step (for the paper's TDE
    law, u(k-1)); an estimator may ignore it. `oracle_v_prev` is only passed to estimators with
    `needs_oracle = True`. The whole protocol (options class, optional plain-float update, ...)
    and the registry of estimators by name: `controllers.estimator_registry`.
    """

    name: str

    def reset(self, ctx: ControlContext) -> None: ...

    def update(
        self, z: np.ndarray, prediction: np.ndarray, oracle_v_prev: np.ndarray | None = None
    ) -> np.ndarray: ...


# --- options: declared, typed, validated (no kwargs copied into __dict__) -------------------------


def make_options(options_cls: type, values: dict[str, Any] | None, owner: str) -> Any:
    """Build a frozen options dataclass from user values, rejecting unknown keys and bad types.

    Values must already have the field's type (an int is accepted for a float field): the one
    place where text is turned into numbers is `convert_text`, used only where the user can type
    nothing but text (`--controller-opt`). Every error names the owner, the field, the value and
    what is allowed. Renamed options and values still work, with a warning (controllers.renamed).
    """
    values = current_options(options_cls, dict(values or {}), owner)
    fields = {f.name: f for f in dataclasses.fields(options_cls)}
    hints = typing.get_type_hints(options_cls)
    unknown = sorted(set(values) - set(fields))
    if unknown:
        raise ControllerError(
            f"{owner}: unknown option {unknown[0]!r}; "
            f"allowed: {', '.join(sorted(fields)) or 'none'}"
        )
    converted = {name: _convert(owner, name, raw, hints[name]) for name, raw in values.items()}
    opts = options_cls(**converted)
    check = getattr(opts, "validate", None)
    if check is not None:
        check(owner)
    return opts


def _convert(owner: str, name: str, raw: Any, hint: Any) -> Any:
    choices = typing.get_args(hint) if typing.get_origin(hint) is typing.Literal else None
    if choices:
        if raw not in choices:
            raise ControllerError(
                f"{owner}: option {name}={raw!r} not allowed; "
                f"choose one of {', '.join(map(str, choices))}"
            )
        return raw
    ok = True
    if hint is bool:
        ok = isinstance(raw, bool)
    elif hint is int:
        ok = isinstance(raw, int) and not isinstance(raw, bool)
    elif hint is float:
        ok = isinstance(raw, int | float) and not isinstance(raw, bool) and math.isfinite(raw)
        raw = float(raw) if ok else raw
    elif hint is str:
        ok = isinstance(raw, str)
    if not ok:
        raise ControllerError(
            f"{owner}: option {name}={raw!r} is not a valid {getattr(hint, '__name__', hint)}"
            + (" (a finite number)" if hint is float else "")
        )
    return raw


_TRUE, _FALSE = ("true", "1", "yes"), ("false", "0", "no")


def convert_text(hint: Any, text: str) -> Any:
    """A command-line string as a value of the field's type (ASCII digits only: '٣' is no 3).

    Raises ValueError for text that is not of the type; make_options then checks ranges."""
    if hint is bool:
        if text.lower() not in _TRUE + _FALSE:
            raise ValueError(text)
        return text.lower() in _TRUE
    if hint in (int, float):
        if not text.isascii() or not text.strip():
            raise ValueError(text)
        if hint is int:
            return int(text)
        return float(text)
    return text


def require(cond: bool, owner: str, name: str, value: Any, allowed: str) -> None:
    """Raise a ControllerError naming the option, its value and the allowed range unless cond."""
    if not cond:
        raise ControllerError(f"{owner}: option {name}={value!r} out of range; allowed: {allowed}")


@dataclass
class DeadReckoning:
    """The position a law believes in: eta_hat(k+1) = eta_hat(k) + T J(psi_c) v_hat(k),
    eta_hat(0) = 0 (never measured), unless the observation carries a position fix: then
    eta_hat(k) = the fix (age 0), or the fix of step k-1 plus the last step T J v_hat(k-1)
    (age 1: the one-step reading eta_hat(k) = eta(k-1) + T J v_hat(k-1))."""

    T: float = 0.0
    J: np.ndarray = field(default_factory=lambda: np.eye(3))
    eta_hat: np.ndarray = field(default_factory=lambda: np.zeros(3))
    last_step: np.ndarray = field(default_factory=lambda: np.zeros(3))  # T J v_hat(k-1)

    def reset(self, ctx: ControlContext) -> None:
        self.T = ctx.T
        self.J = ctx.rotation()
        self.eta_hat = np.zeros(3)
        self.last_step = np.zeros(3)

    def correct(self, obs: Observation) -> np.ndarray:
        """This step's position estimate: dead-reckoned, or from the observation's fix."""
        if obs.eta_fix is not None:
            fix = np.asarray(obs.eta_fix, float)
            self.eta_hat = fix + self.last_step if obs.eta_fix_age == 1 else fix
        return self.eta_hat

    def advance(self, v_hat: np.ndarray) -> None:
        """Integrate the estimated velocity over one sampling period (after it was used at k)."""
        self.last_step = self.T * (self.J @ v_hat)
        self.eta_hat = self.eta_hat + self.last_step


def position_from_fix(obs: Observation, last_step: list[float]) -> list[float]:
    """`DeadReckoning.correct` on plain floats (the laws' fast paths), for an observation
    that carries a fix: the fix, or the fix of step k-1 plus the law's last step T J v_hat."""
    f = obs.eta_fix.tolist()
    if obs.eta_fix_age == 1:
        return [f[0] + last_step[0], f[1] + last_step[1], f[2] + last_step[2]]
    return f


# --- optional batch protocol: many seeds of one cell stepped together -----------------------------


class ObservationBatch(NamedTuple):
    """`Observation` for B seeds stepped in lockstep: every field gains a leading seed axis.

    k and t are (B,) (equal across seeds: all seeds of a batch are at the same step); the vectors
    are (B, 3). Read-only views: a controller must not edit them.
    """

    k: np.ndarray
    t: np.ndarray
    z: np.ndarray
    eta_r: np.ndarray
    v_r: np.ndarray
    a_r: np.ndarray
    eta_r_next: np.ndarray
    v_r_next: np.ndarray
    a_r_next: np.ndarray
    oracle_v_prev: np.ndarray | None = None
    eta_fix: np.ndarray | None = None  # (B, 3): each seed's position fix, as in Observation
    eta_fix_age: int = 0


@runtime_checkable
class BatchController(Protocol):
    """Optional: a controller that can also step B seeds at once (a researcher's never has to).

    `reset_batch` gets one context per seed, each with that seed's own `rng` (the same stream the
    serial run would get), and `step_batch` returns the (B, 3) commands. Seed b's command must be
    what `step` would return for seed b alone: the batch is a faster way to compute the same runs.
    Optional members the batched runner uses when present:
      - `batch_supported() -> bool`: False to fall back to per-seed runs (e.g. an estimator
        without a batch version);
      - `estimate_batch() -> (eta_hat (B, 3), v_hat (B, 3))`, as `estimate`;
      - `info_batch() -> list[dict[str, float]]`, as `info`, one per seed.
    """

    name: str

    def reset_batch(self, ctxs: typing.Sequence[ControlContext]) -> None: ...

    def step_batch(self, obs: ObservationBatch) -> np.ndarray: ...
