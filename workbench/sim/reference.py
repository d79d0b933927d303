"""Reference trajectories: position, velocity and acceleration at any time, analytically.

Every reference is a frozen dataclass with `sample(t) -> (pos, vel, acc)` for an array of times
(each output shape (len(t), 3), earth frame), so a control law can preview step k+1 exactly.
The paper's reference is eq. (48): x = 2 sin(pi t / 20), y = 0.4 t + 1, z = 5.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from workbench.sim.fields import INF, Range, check_ranges, spec

Triple = tuple[float, float, float]


def _check_triple(name: str, value: Triple) -> None:
    if len(value) != 3 or not all(isinstance(v, (int, float)) and math.isfinite(v) for v in value):
        raise ValueError(f"reference.{name}={list(value)!r}: need 3 finite numbers (x, y, z)")


@dataclass(frozen=True)
class PaperReference:
    """Eq. (48): x = A sin(pi t / 20), y = rate t + offset, z = depth (the vehicle starts at 0).

    The defaults are the paper's (A = 2 m, 0.4 m/s, 1 m, 5 m); they are fields so that other
    readings of the paper (e.g. a 0.5-m depth step, see the report) can be run by name.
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
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value)):
                raise ValueError(f"reference.{name}={value!r}: must be a finite number")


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
        if times[0] != 0 or any(b <= a for a, b in zip(times, times[1:], strict=False)):
            raise ValueError(
                f"reference.times={times!r}: must start at 0 and be strictly increasing"
            )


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
