"""Reference trajectories: position, velocity and acceleration at any time, analytically.

Every reference is a frozen dataclass with `sample(t) -> (pos, vel, acc)` for an array of times
(each output shape (len(t), 3), earth frame), so a control law can preview step k+1 exactly.
The paper's reference is eq. (48): x = 2 sin(pi t / 20), y = 0.4 t + 1, z = 5.

`extent(duration)` bounds |position|, |velocity| and |acceleration| over [0, duration]
analytically, so a scenario can reject an absurd reference (a near-zero period, a huge depth)
when it is loaded, before any controller is blamed for it (see REFERENCE_LIMITS).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field

import numpy as np

from workbench.sim.fields import INF, Range, check_ranges, spec

Triple = tuple[float, float, float]

# What a reference may ask of an AUV over a run: beyond these it is a typo or a unit error,
# and no controller could follow it (the paper's reference: 41 m, 0.4 m/s, 0.05 m/s^2).
REFERENCE_LIMITS = {"position": 1e4, "velocity": 50.0, "acceleration": 100.0}
_UNITS = {"position": "m", "velocity": "m/s", "acceleration": "m/s^2"}


def _is_number(v: object) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


def _check_triple(name: str, value: Triple) -> None:
    if not isinstance(value, (tuple, list)) or len(value) != 3:
        raise ValueError(f"reference.{name}={value!r}: need a list of 3 numbers (x, y, z)")
    if not all(_is_number(v) for v in value):
        raise ValueError(f"reference.{name}={list(value)!r}: need 3 finite numbers (x, y, z)")


def _check_number(name: str, value: object) -> None:
    if not _is_number(value):
        raise ValueError(f"reference.{name}={value!r}: must be a finite number")


def _rate(period: float) -> float:
    """Angular rate 2 pi / period, 0 for period <= 0 (constant), inf for a vanishing period."""
    if period <= 0:
        return 0.0
    try:
        return 2.0 * math.pi / period
    except (OverflowError, ZeroDivisionError):
        return math.inf


def _times(a: float, b: float) -> float:
    """|a| |b|, with 0 x inf = 0 (a zero amplitude stays constant at any rate)."""
    return 0.0 if a == 0 or b == 0 else abs(a) * abs(b)


def check_extent(ref: object, duration: float, preview: float = 0.0) -> None:
    """Raise ValueError naming the reference's fields if it exceeds REFERENCE_LIMITS within
    `duration` plus the `preview` time the controller reads past its end."""
    pos, vel, acc = ref.extent(duration + preview)  # type: ignore[attr-defined]
    for quantity, value in (("position", pos), ("velocity", vel), ("acceleration", acc)):
        limit = REFERENCE_LIMITS[quantity]
        if not value <= limit:  # NaN too
            fields_text = ", ".join(
                f"{f.name}={getattr(ref, f.name)!r}"
                for f in dataclasses.fields(ref)  # type: ignore[arg-type]
                if f.init
            )
            unit = _UNITS[quantity]
            raise ValueError(
                f"reference (kind {ref.kind!r}: {fields_text}): its {quantity} reaches "  # type: ignore[attr-defined]
                f"{value:.3g} {unit} within duration={duration:g} s"
                + (f" (and the {preview:g} s previewed past it)" if preview else "")
                + "; allowed at most "
                f"{limit:g} {unit}"
            )


@dataclass(frozen=True)
class PaperReference:
    """Eq. (48): x = A sin(pi t / 20), y = rate t + offset, z = depth (the vehicle starts at 0).

    The defaults are the paper's (A = 2 m, 0.4 m/s, 1 m, 5 m); they are fields so that other
    trajectories of the same shape can be run by name (the report runs a 0.5-m depth step to
    show a scaling coincidence, not as a reading of the paper).
    """

    x_amplitude: float = 2.0
    y_rate: float = 0.4
    y_offset: float = 1.0
    z_depth: float = 5.0
    kind: str = field(default="paper", init=False)

    def sample(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        t = np.asarray(t, dtype=float)
        w = math.pi / 20.0
        a, rate = self.x_amplitude, self.y_rate
        pos = np.stack(
            [a * np.sin(w * t), rate * t + self.y_offset, np.full_like(t, self.z_depth)], axis=-1
        )
        vel = np.stack([a * w * np.cos(w * t), np.full_like(t, rate), np.zeros_like(t)], axis=-1)
        acc = np.stack([-a * w * w * np.sin(w * t), np.zeros_like(t), np.zeros_like(t)], axis=-1)
        return pos, vel, acc

    def validate(self) -> None:
        for name in ("x_amplitude", "y_rate", "y_offset", "z_depth"):
            _check_number(name, getattr(self, name))

    def extent(self, duration: float) -> Triple:
        w = math.pi / 20.0
        a = abs(self.x_amplitude)
        pos = max(a, abs(self.y_rate) * duration + abs(self.y_offset), abs(self.z_depth))
        return pos, max(a * w, abs(self.y_rate)), a * w * w


@dataclass(frozen=True)
class StepReference:
    """Constant target position (a set-point step at t = 0)."""

    target: Triple = (1.0, 1.0, 1.0)
    kind: str = field(default="step", init=False)

    def sample(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        t = np.asarray(t, dtype=float)
        pos = np.broadcast_to(np.asarray(self.target, float), (*t.shape, 3)).copy()
        return pos, np.zeros_like(pos), np.zeros_like(pos)

    def validate(self) -> None:
        _check_triple("target", self.target)

    def extent(self, duration: float) -> Triple:
        return max(abs(v) for v in self.target), 0.0, 0.0


@dataclass(frozen=True)
class RampReference:
    """start + velocity * t."""

    start: Triple = (0.0, 0.0, 0.0)
    velocity: Triple = (0.2, 0.2, 0.1)
    kind: str = field(default="ramp", init=False)

    def sample(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        t = np.asarray(t, dtype=float)[..., None]
        start, vel = np.asarray(self.start, float), np.asarray(self.velocity, float)
        pos = start + vel * t
        return pos, np.broadcast_to(vel, pos.shape).copy(), np.zeros_like(pos)

    def validate(self) -> None:
        _check_triple("start", self.start)
        _check_triple("velocity", self.velocity)

    def extent(self, duration: float) -> Triple:
        pos = max(
            abs(s) + abs(v) * duration for s, v in zip(self.start, self.velocity, strict=True)
        )
        return pos, max(abs(v) for v in self.velocity), 0.0


@dataclass(frozen=True)
class SineReference:
    """offset + amplitude * sin(2 pi t / period + phase), per axis (period <= 0 means constant)."""

    offset: Triple = (0.0, 0.0, 0.0)
    amplitude: Triple = (1.0, 1.0, 0.5)
    period: Triple = (40.0, 40.0, 40.0)
    phase: Triple = (0.0, 0.0, 0.0)
    kind: str = field(default="sine", init=False)

    def sample(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        t = np.asarray(t, dtype=float)[..., None]
        amp = np.asarray(self.amplitude, float)
        period = np.asarray(self.period, float)
        w = np.where(period > 0, 2.0 * np.pi / np.where(period > 0, period, 1.0), 0.0)
        arg = w * t + np.asarray(self.phase, float)
        pos = np.asarray(self.offset, float) + amp * np.sin(arg)
        vel = amp * w * np.cos(arg)
        acc = -amp * w * w * np.sin(arg)
        return pos, vel, acc

    def validate(self) -> None:
        for name in ("offset", "amplitude", "period", "phase"):
            _check_triple(name, getattr(self, name))

    def extent(self, duration: float) -> Triple:
        axes = list(zip(self.offset, self.amplitude, self.period, strict=True))
        pos = max(abs(o) + abs(a) for o, a, _ in axes)
        vel = max(_times(a, _rate(p)) for _, a, p in axes)
        acc = max(_times(_times(a, _rate(p)), _rate(p)) for _, a, p in axes)
        return pos, vel, acc


@dataclass(frozen=True)
class HelixReference:
    """A circle of `radius` in the x-y plane at angular rate 2 pi/period, descending at `climb`."""

    radius: float = spec(3.0, unit="m", range=Range(0, INF, hi_open=True))
    period: float = spec(60.0, unit="s", range=Range(0, INF, lo_open=True, hi_open=True))
    climb: float = spec(0.05, unit="m/s", range=Range(-INF, INF, lo_open=True, hi_open=True))
    center: Triple = (0.0, 0.0, 0.0)
    kind: str = field(default="helix", init=False)

    def sample(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        t = np.asarray(t, dtype=float)
        w = 2.0 * math.pi / self.period
        c, s = np.cos(w * t), np.sin(w * t)
        cx, cy, cz = self.center
        r = self.radius
        pos = np.stack([cx + r * s, cy + r * (1.0 - c), cz + self.climb * t], axis=-1)
        vel = np.stack([r * w * c, r * w * s, np.full_like(t, self.climb)], axis=-1)
        acc = np.stack([-r * w * w * s, r * w * w * c, np.zeros_like(t)], axis=-1)
        return pos, vel, acc

    def validate(self) -> None:
        check_ranges(self, "reference.")
        _check_triple("center", self.center)

    def extent(self, duration: float) -> Triple:
        w, r = _rate(self.period), abs(self.radius)
        cx, cy, cz = (abs(c) for c in self.center)
        pos = max(cx + r, cy + 2 * r, cz + abs(self.climb) * duration)
        return pos, max(_times(r, w), abs(self.climb)), _times(_times(r, w), w)


@dataclass(frozen=True)
class WaypointReference:
    """Waypoints joined by quintic (minimum-jerk) segments: smooth position, velocity, acceleration.

    `times` are the arrival times (strictly increasing, first 0); before 0 and after the last
    time the reference rests at the first/last waypoint.
    """

    points: tuple[Triple, ...] = ((0.0, 0.0, 0.0), (5.0, 0.0, 2.0), (5.0, 5.0, 2.0))
    times: tuple[float, ...] = (0.0, 30.0, 60.0)
    kind: str = field(default="waypoints", init=False)

    def sample(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        t = np.asarray(t, dtype=float)
        pts = np.asarray(self.points, float)
        times = np.asarray(self.times, float)
        seg = np.clip(np.searchsorted(times, t, side="right") - 1, 0, len(times) - 2)
        t0, t1 = times[seg], times[seg + 1]
        dur = t1 - t0
        s = np.clip((t - t0) / dur, 0.0, 1.0)
        moving = ((t >= t0) & (t <= t1)).astype(float)
        # minimum-jerk blend h(s) = 10 s^3 - 15 s^4 + 6 s^5 and its derivatives
        h = s**3 * (10 - 15 * s + 6 * s * s)
        dh = 30 * s * s * (1 - s) ** 2 / dur * moving
        ddh = 60 * s * (1 - 3 * s + 2 * s * s) / dur**2 * moving
        p0, p1 = pts[seg], pts[seg + 1]
        delta = p1 - p0
        pos = p0 + h[..., None] * delta
        return pos, dh[..., None] * delta, ddh[..., None] * delta

    def validate(self) -> None:
        if len(self.points) < 2 or len(self.points) != len(self.times):
            raise ValueError(
                f"reference.points: need >= 2 waypoints and one time each "
                f"(got {len(self.points)} points, {len(self.times)} times)"
            )
        for p in self.points:
            _check_triple("points", p)
        times = list(self.times)
        if not all(_is_number(t) for t in times):
            raise ValueError(f"reference.times={times!r}: need finite numbers (s)")
        if times[0] != 0 or any(b <= a for a, b in zip(times, times[1:], strict=False)):
            raise ValueError(
                f"reference.times={times!r}: must start at 0 and be strictly increasing"
            )

    def extent(self, duration: float) -> Triple:
        """Minimum-jerk peaks: |h'| <= 1.875 / dur, |h''| <= 5.7735 / dur^2 per segment."""
        pos = max(abs(v) for p in self.points for v in p)
        vel = acc = 0.0
        for i in range(len(self.points) - 1):
            dur = self.times[i + 1] - self.times[i]
            delta = max(abs(b - a) for a, b in zip(self.points[i], self.points[i + 1], strict=True))
            vel = max(vel, 1.875 * delta / dur)
            acc = max(acc, 5.7736 * delta / (dur * dur))
        return pos, vel, acc


Reference = (
    PaperReference
    | StepReference
    | RampReference
    | SineReference
    | HelixReference
    | WaypointReference
)

REFERENCE_KINDS: dict[str, type] = {
    "paper": PaperReference,
    "step": StepReference,
    "ramp": RampReference,
    "sine": SineReference,
    "helix": HelixReference,
    "waypoints": WaypointReference,
}
