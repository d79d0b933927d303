"""A stored trace (what figures and metrics of traces need of a run, every 0.1 s) as one
database row (its body velocity in a row of `trace_velocity` beside): each array as
zlib-compressed little-endian float64 bytes, so the values are exactly those the trace held
(rounded to 4 decimals when it was made), at about half the size of their JSON text."""

from __future__ import annotations

import zlib
from typing import Any

import numpy as np

ARRAYS = ("t", "eta", "eta_r", "eta_hat", "tau", "step_us_percentiles")
PER_AXIS = frozenset({"eta", "eta_r", "eta_hat", "tau"})  # shape (n, 3)
COLUMNS = ("run_id", "samples", "estimates", *ARRAYS, "status", "fail_time")
_LEVEL = 1  # the fastest: on these short arrays about the size of level 6, at half the time


def _pack(values: Any) -> bytes:
    a = np.ascontiguousarray(values, dtype="<f8")
    return zlib.compress(a.tobytes(), _LEVEL)


class TraceDamaged(ValueError):
    """A stored trace that does not decode, or whose arrays disagree with its sample counts."""


def _unpack(blob: bytes, per_axis: bool) -> np.ndarray:
    try:
        a = np.frombuffer(zlib.decompress(blob), dtype="<f8").astype(float)
    except (zlib.error, ValueError, TypeError) as exc:  # truncated, or not our bytes
        raise TraceDamaged(f"{type(exc).__name__}: {exc}") from None
    if per_axis and a.size % 3:
        raise TraceDamaged(f"{a.size} values, not 3 per sample")
    return a.reshape(-1, 3) if per_axis and a.size else a


def _finite(value: Any) -> float | None:
    if value is None:
        return None
    value = float(value)
    return value if np.isfinite(value) else None


def trace_row(rid: str, trace: dict[str, Any]) -> tuple:
    """The database row of a trace as `downsample_trace` gives it."""
    packed = [_pack(trace.get(name, ())) for name in ARRAYS]
    samples = len(trace["t"])
    estimates = len(trace.get("eta_hat", ()))
    return (rid, samples, estimates, *packed, trace["status"], _finite(trace.get("fail_time")))


def velocity_row(rid: str, trace: dict[str, Any]) -> tuple[str, bytes]:
    """The trace_velocity row of a trace: its body velocity `nu` at the trace's samples."""
    return rid, _pack(trace["nu"])


def velocity_from_blob(blob: bytes) -> np.ndarray:
    return _unpack(blob, per_axis=True)


def trace_from_row(row: tuple) -> dict[str, Any]:
    """The trace dict of a database row: arrays as float arrays, as the JSON traces read."""
    values = dict(zip(COLUMNS, row, strict=True))
    out: dict[str, Any] = {}
    for name in ARRAYS:
        try:
            out[name] = _unpack(values[name], name in PER_AXIS)
        except TraceDamaged as exc:
            raise TraceDamaged(f"{name}: {exc}") from None
    if len(out["t"]) != values["samples"]:
        raise TraceDamaged(f"t has {len(out['t'])} samples, the row says {values['samples']}")
    out["status"] = values["status"]
    out["fail_time"] = values["fail_time"]
    return out
