"""A frozen, validated `Scenario`: all that defines one closed-loop experiment but the controller.

Built-ins by name (`builtin_scenario`), or TOML (`load_scenario`). Every validation error is a
`ScenarioError` whose message names the field, the bad value and the allowed range.

Uncertainty: `vehicle` is the *nominal* vehicle (what a model-based controller is told);
the plant integrates `vehicle.scaled(added_mass_scale, drag_scale, buoyancy_scale)`, which the
controllers are never told.

Limits (checked in `workbench.sim.scenario_checks`): a run may ask for at most
MAX_INTEGRATION_STEPS plant RK4 steps (duration / dt: the paper's run is 10^4; 10^7 is minutes
of work), variances at most MAX_VARIANCE, and a reference within
workbench.sim.reference.REFERENCE_LIMITS. Derived quantities (the scaled plant, the
reference over the run) are checked after every scaling and override, and the error names the
fields the user set. The digest hashes canonical values (1 and 1.0, -0.0 and 0.0 are one
value), so the same physics always has the same digest and cache key.
"""

from __future__ import annotations

import dataclasses
import functools
import hashlib
import json
import math
import tomllib
import typing
from collections.abc import Callable
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any, Literal

from workbench.errors import ScenarioError, did_you_mean
from workbench.sim.fields import Range, spec
from workbench.sim.model import INTEGRATION_STEP, VehicleParams
from workbench.sim.noise import (
    NOISE_FREE,
    PAPER_CASES,
    PROCESS_NOISE_MODES,
    NoiseCase,
    ProcessNoiseMode,
)
from workbench.sim.reference import PaperReference, Reference
from workbench.sim.scenario_checks import check_derived, check_ranges
from workbench.sim.scenario_tables import (
    coerce_top,
    noise_case_as_noise,
    noise_table,
    reference_table,
    vehicle_table,
)

PAPER_KP = (19.0, 8.0, 3.0)
PAPER_KD = (37.0, 15.0, 4.0)


HALF_PI = math.pi / 2
PositionMode = Literal["dead_reckoned", "measured", "one_step"]
POSITION_MODES: tuple[str, ...] = typing.get_args(PositionMode)
# fields added after results were stored, with the default the digest leaves out
LATER_FIELDS: dict[str, Any] = {
    "position": "dead_reckoned",
    "position_sigma": 0.0,
    "measurement": "noisy",
}
Measurement = Literal["noisy", "true"]
MEASUREMENTS: tuple[str, ...] = typing.get_args(Measurement)


@dataclass(frozen=True)
class Scenario:
    """One experiment setting. Times in s, forces in N; per-axis tuples are (x, y, z)."""

    name: str = spec("custom", doc="label in tables and traces")
    vehicle: VehicleParams = spec(
        doc='nominal vehicle: a preset (vehicle = "bluerov2-heavy"; default paper-auv, Table 2) '
        'or table [vehicle], with preset = "NAME" to start from one',
        default_factory=VehicleParams,
    )
    noise: NoiseCase = spec(
        doc="noise variances, table [noise]", default_factory=lambda: PAPER_CASES[1]
    )
    noise_case: int | None = spec(1, doc="the paper's case number 1-3, or none for custom noise")
    process_noise: ProcessNoiseMode = spec(
        "none", doc="how Q enters the plant: none, velocity, force or per_step"
    )
    reference: Reference = spec(doc="table [reference], see below", default_factory=PaperReference)
    dt: float = spec(
        INTEGRATION_STEP,
        unit="s",
        doc="RK4 step of the plant; T must be a multiple of it",
        range=Range(0, 1, lo_open=True),
    )
    T: float = spec(0.01, unit="s", doc="control sampling time", range=Range(0, 10, lo_open=True))
    duration: float = spec(100.0, unit="s", doc="length of the run", range=Range("T", 1e5))
    steady_start: float = spec(
        20.0,
        unit="s",
        doc="steady-state RMS window is t >= steady_start",
        range=Range(0, "duration - T"),
    )
    seed: int = spec(0, doc="default seed of a run (integers in [0, 2^63))")
    kp: tuple[float, float, float] = spec(
        PAPER_KP,
        unit="1/s^2 or N/m",
        doc="proportional gains (x, y, z): 1/s^2 in the TDC-type laws and the M_RB law "
        "(acceleration per m of error), N/m in the linear PD (force per m)",
        range=Range(0, 1e6),
    )
    kd: tuple[float, float, float] = spec(
        PAPER_KD,
        unit="1/s or N s/m",
        doc="derivative gains (x, y, z): 1/s in the TDC-type laws and the M_RB law, N s/m in "
        "the linear PD",
        range=Range(0, 1e6),
    )
    psi_c: float = spec(
        0.0,
        unit="rad",
        doc="held heading",
        range=Range(-HALF_PI, HALF_PI, lo_open=True, hi_open=True),
    )
    tau_max: float = spec(
        math.inf,
        unit="N",
        doc='thruster saturation on every axis ("inf" or "none": none, as in the paper)',
        range=Range(0, math.inf, lo_open=True, finite=False),
    )
    added_mass_scale: float = spec(
        1.0, doc="plant added mass = scale x nominal (unknown to controllers)", range=Range(0, 100)
    )
    drag_scale: float = spec(1.0, doc="plant drag = scale x nominal", range=Range(0, 100))
    buoyancy_scale: float = spec(1.0, doc="plant W = scale x nominal", range=Range(0, 100))
    current: tuple[float, float, float] = spec(
        (0.0, 0.0, 0.0), unit="m/s", doc="constant ocean current, earth frame", range=Range(-10, 10)
    )
    current_tau: float = spec(
        0.0,
        unit="s",
        doc="Gauss-Markov time constant of a varying current (0: constant)",
        range=Range(0, 1e6),
    )
    current_sigma: float = spec(
        0.0,
        unit="m/s",
        doc="stationary std of the varying current per axis (needs current_tau > 0)",
        range=Range(0, 10),
    )
    divergence_bound: float = spec(
        1000.0,
        unit="m",
        doc="|position error| beyond this stops the run as diverged",
        range=Range(0, 1e9, lo_open=True),
    )
    position: PositionMode = spec(
        "dead_reckoned",
        doc="what the controller knows of its position: dead_reckoned (never measured), "
        "measured (a fix of eta(k) each step) or one_step (a fix of eta(k-1), propagated by "
        "T J v_hat(k-1))",
    )
    position_sigma: float = spec(
        0.0,
        unit="m",
        doc="std of the position fix per axis (0: the true position)",
        range=Range(0, 100),
    )
    measurement: Measurement = spec(
        "noisy",
        doc="what the velocity sensor returns: noisy (v + N(0, R)) or true (v itself, while "
        "every filter still assumes R: eq. (46) read literally; not realizable)",
    )

    def __post_init__(self) -> None:
        validate(self)

    @property
    def n_steps(self) -> int:
        return int(round(self.duration / self.T))

    @property
    def substeps(self) -> int:
        """Plant RK4 steps per control period (T is a multiple of dt)."""
        return int(round(self.T / self.dt))

    def plant_vehicle(self) -> VehicleParams:
        return self.vehicle.scaled(self.added_mass_scale, self.drag_scale, self.buoyancy_scale)

    def with_(self, **changes: Any) -> Scenario:
        return replace(self, **changes)

    def to_dict(self) -> dict[str, Any]:
        d = dataclasses.asdict(self)
        d["reference"] = {"kind": self.reference.kind, **dataclasses.asdict(self.reference)}
        d["tau_max"] = None if math.isinf(self.tau_max) else self.tau_max
        return d

    def digest(self) -> str:
        """A short stable hash of every field but the seed (which a run names separately).
        Fields added after results were first stored are left out at their default, so an
        earlier scenario keeps its digest (and its runs their ids). Computed once per object
        (it is frozen): a study asks it for every run."""
        cached = self.__dict__.get("_digest")
        if cached is None:
            d = self.to_dict()
            d.pop("seed")
            for name, default in LATER_FIELDS.items():
                if d.get(name) == default:
                    d.pop(name)
            blob = json.dumps(canonical(d), sort_keys=True, default=str).encode()
            cached = hashlib.sha256(blob).hexdigest()[:12]
            object.__setattr__(self, "_digest", cached)
        return cached


def canonical(value: Any) -> Any:
    """Plain data with one spelling per value: numbers as floats (-0.0 as 0.0), tuples as lists."""
    if isinstance(value, dict):
        return {str(k): canonical(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [canonical(v) for v in value]
    if isinstance(value, bool) or value is None or isinstance(value, str):
        return value
    if isinstance(value, (int, float)):
        f = float(value)
        return 0.0 if f == 0 else f
    return value


def validate(s: Scenario) -> None:
    """Check every field; raise ScenarioError naming the first bad one.

    The choices here; the numbers against their declared `Range` and what the run will use
    after every scaling and override in `workbench.sim.scenario_checks`."""
    if not isinstance(s.name, str) or not s.name:
        raise ScenarioError(f"name={s.name!r}: must be a non-empty string")
    try:
        s.vehicle.validate()
        s.noise.validate()
        s.reference.validate()
    except ScenarioError:
        raise
    except ValueError as exc:
        raise ScenarioError(str(exc)) from None
    if s.process_noise not in PROCESS_NOISE_MODES:
        raise ScenarioError(
            f"process_noise={s.process_noise!r}: allowed one of {', '.join(PROCESS_NOISE_MODES)}"
        )
    if s.position not in POSITION_MODES:
        raise ScenarioError(f"position={s.position!r}: allowed one of {', '.join(POSITION_MODES)}")
    if s.measurement not in MEASUREMENTS:
        raise ScenarioError(
            f"measurement={s.measurement!r}: allowed one of {', '.join(MEASUREMENTS)}"
        )
    if s.position_sigma > 0 and s.position == "dead_reckoned":
        raise ScenarioError(
            f"position_sigma={s.position_sigma!r}: needs position = measured or one_step "
            "(a dead-reckoned vehicle has no position fix)"
        )
    if s.noise_case is not None and s.noise_case not in PAPER_CASES:
        raise ScenarioError(f"noise_case={s.noise_case!r}: allowed 1, 2, 3 or none")
    if not isinstance(s.seed, int) or isinstance(s.seed, bool) or s.seed < 0 or s.seed >= 2**63:
        raise ScenarioError(f"seed={s.seed!r}: allowed integers in [0, 2^63)")
    check_ranges(s)
    check_derived(s)


FIELD_UNITS = {f.name: f.metadata.get("unit", "") for f in dataclasses.fields(Scenario)}


# --- built-ins ------------------------------------------------------------------------------------


def _paper(case: int, duration: float, suffix: str = "") -> Scenario:
    return Scenario(
        name=f"paper-case{case}{suffix}",
        noise=PAPER_CASES[case],
        noise_case=case,
        duration=duration,
    )


# name -> how to build it (built on demand: a study file names one per sweep point)
_BUILTINS: dict[str, Callable[[], Scenario]] = {
    **{
        name: make
        for case in (1, 2, 3)
        for name, make in (
            (f"paper-case{case}", functools.partial(_paper, case, 100.0)),
            (f"paper-case{case}-mpc", functools.partial(_paper, case, 80.0, "-mpc")),
        )
    },
    "noise-free": lambda: Scenario(name="noise-free", noise=NOISE_FREE, noise_case=None),
}


def builtin_scenarios() -> dict[str, Scenario]:
    """The paper's settings: cases 1-3 at T = 0.01 s for 100 s, and the 80-s runs of Table 7."""
    return {name: make() for name, make in _BUILTINS.items()}


def builtin_scenario(name: str) -> Scenario:
    make = _BUILTINS.get(name)
    if make is None:
        raise ScenarioError(
            f"scenario={name!r}: unknown; built-ins are {', '.join(_BUILTINS)}"
            + did_you_mean(name, _BUILTINS)
        )
    return make()


# --- TOML -----------------------------------------------------------------------------------------

_TOP_KEYS = {f.name for f in dataclasses.fields(Scenario)} - {"vehicle", "noise", "reference"}
_TOP_KEYS |= {"base", "vehicle", "noise", "reference"}


def load_scenario(path: str | Path) -> Scenario:
    """Read a scenario from TOML. No code is executed; unknown keys are errors.

    Layout: top-level fields of `Scenario` (T, duration, seed, ...), optional `base = "paper-case1"`
    to start from a built-in, and tables [vehicle], [noise] (case = 1..3 or q = [...], r = [...],
    mode = "none"|"velocity"|"force"), [reference] (kind = "paper"|"step"|... and its fields).
    """
    path = Path(path)
    try:
        data = tomllib.loads(path.read_text())
    except FileNotFoundError:
        raise ScenarioError(f"scenario file {str(path)!r}: not found") from None
    except IsADirectoryError:
        raise ScenarioError(f"scenario file {str(path)!r}: is a directory") from None
    except OSError as exc:
        raise ScenarioError(
            f"scenario file {str(path)!r}: cannot be read ({exc.strerror})"
        ) from None
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise ScenarioError(f"scenario file {str(path)!r}: not valid TOML ({exc})") from None
    return scenario_from_dict(data, default_name=path.stem)


def scenario_from_dict(data: dict[str, Any], default_name: str = "custom") -> Scenario:
    """Build a Scenario from plain data (as TOML gives it); every error names its key."""
    if not isinstance(data, dict):
        raise ScenarioError("scenario: expected a table of fields")
    unknown = sorted(set(data) - _TOP_KEYS)
    if unknown:
        raise ScenarioError(
            f"{unknown[0]}: unknown key; allowed: {', '.join(sorted(_TOP_KEYS))}"
            + did_you_mean(unknown[0], _TOP_KEYS)
        )
    base_name = data.get("base")
    if base_name is not None and not isinstance(base_name, str):
        raise ScenarioError(f"base={base_name!r}: must be a built-in scenario name")
    base = builtin_scenario(base_name) if base_name else Scenario(name=default_name)
    data = {k: v for k, v in data.items() if k != "base"}
    data.setdefault("name", base.name if base_name else default_name)
    return with_overrides(base, data)


def with_overrides(base: Scenario, data: dict[str, Any]) -> Scenario:
    """`base` with fields changed as a TOML file would change them (same checks, same errors):
    top-level fields of their type, and [vehicle], [noise], [reference] as tables."""
    unknown = sorted(set(data) - _TOP_KEYS - {"name"} | ({"base"} & set(data)))
    if unknown:
        allowed = sorted(_TOP_KEYS - {"base"})
        raise ScenarioError(
            f"{unknown[0]}: unknown key; allowed: {', '.join(allowed)}"
            + did_you_mean(unknown[0], allowed)
        )
    data = noise_case_as_noise(data)
    changes: dict[str, Any] = {}
    if "name" in data:
        if not isinstance(data["name"], str):
            raise ScenarioError(f"name={data['name']!r}: must be a non-empty string")
        changes["name"] = data["name"]
    for key, value in data.items():
        if key in ("name", "vehicle", "noise", "reference"):
            continue
        value = list(value) if isinstance(value, tuple) else value  # Python callers
        changes[key] = coerce_top(key, value, getattr(base, key))
    vehicle, ref = data.get("vehicle"), data.get("reference")
    if isinstance(vehicle, VehicleParams):
        changes["vehicle"] = vehicle
    elif "vehicle" in data:
        changes["vehicle"] = vehicle_table(vehicle, base.vehicle)
    if "noise" in data:
        noise, case, mode = noise_table(data["noise"], base)
        changes.update(noise=noise, noise_case=case, process_noise=mode)
    if isinstance(ref, Reference):
        changes["reference"] = ref
    elif "reference" in data:
        changes["reference"] = reference_table(ref)
    try:
        return replace(base, **changes)
    except TypeError as exc:  # a wrong type slipped into a comparison inside validate
        raise ScenarioError(f"scenario: {exc}") from None
