"""Declared allowed ranges and units of number fields, kept next to the fields.

A dataclass field made with `spec(default, unit=..., doc=..., range=Range(...))` carries its
unit, meaning and allowed values as metadata: validation checks against the `Range` and
`python -m workbench docs` prints it, so the two cannot disagree.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import Any

INF = math.inf


@dataclass(frozen=True)
class Range:
    """[lo, hi] (or open ends). A bound given as text is another field's value ("T") or a
    difference of fields ("duration - T"); an infinite bound with an open end means "finite"."""

    lo: float | str
    hi: float | str
    lo_open: bool = False
    hi_open: bool = False
    finite: bool = True  # False: +inf itself is allowed (e.g. no thruster limit)

    def bounds(self, obj: Any) -> tuple[float, float]:
        return _bound(obj, self.lo), _bound(obj, self.hi)

    def text(self) -> str:
        def show(b: float | str) -> str:
            if isinstance(b, str):
                return b
            return ("-inf" if b < 0 else "inf") if math.isinf(b) else f"{b:g}"

        return (
            f"{'(' if self.lo_open else '['}{show(self.lo)}, {show(self.hi)}"
            f"{')' if self.hi_open else ']'}"
        )

    def contains(self, obj: Any, value: Any) -> bool:
        if isinstance(value, bool) or not isinstance(value, (int, float)) or math.isnan(value):
            return False
        if not (math.isfinite(value) or (not self.finite and value == math.inf)):
            return False
        lo, hi = self.bounds(obj)
        above = value > lo if self.lo_open else value >= lo
        below = value < hi if self.hi_open else value <= hi
        return above and below

    def message(self, obj: Any, name: str, value: Any, unit: str = "") -> str:
        """'name=value: allowed range [lo, hi] unit' (and the bounds' values if fields)."""
        here = ""
        if isinstance(self.lo, str) or isinstance(self.hi, str):
            lo, hi = self.bounds(obj)
            here = f" (here [{lo:g}, {hi:g}])"
        return (
            f"{name}={value!r}: allowed range {self.text()}" + (f" {unit}" if unit else "") + here
        )


def _bound(obj: Any, b: float | str) -> float:
    if not isinstance(b, str):
        return float(b)
    first, *rest = (name.strip() for name in b.split(" - "))
    return getattr(obj, first) - sum(getattr(obj, name) for name in rest)


def spec(default: Any = dataclasses.MISSING, *, unit: str = "", doc: str = "", **kw: Any) -> Any:
    """A field with its unit, meaning and (`range=Range(...)`) allowed values as metadata."""
    meta = {"unit": unit, "doc": doc, "range": kw.pop("range", None)}
    return field(default=default, metadata=meta, **kw)


def check_ranges(obj: Any, prefix: str = "") -> None:
    """Raise ValueError naming the first field of `obj` outside its declared `Range` (per item
    for tuples; None is skipped: an optional field left out)."""
    for f in dataclasses.fields(obj):
        r = f.metadata.get("range")
        value = getattr(obj, f.name)
        if r is None or value is None:
            continue
        for v in value if isinstance(value, (tuple, list)) else (value,):
            if not r.contains(obj, v):
                shown = list(value) if isinstance(value, (tuple, list)) else v
                raise ValueError(r.message(obj, f"{prefix}{f.name}", shown, f.metadata["unit"]))
