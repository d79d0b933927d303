"""What a controller declares for the runner to read, checked: its thrust limit, decision
period, oracle and nominal-model needs, and its options (for the trace)."""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import numpy as np


def options_of(controller: Any) -> dict[str, Any]:
    opts = getattr(controller, "options", None)
    if opts is not None and dataclasses.is_dataclass(opts):
        return dataclasses.asdict(opts)
    return dict(opts) if isinstance(opts, dict) else {}


class BadDeclaration(Exception):
    """A controller attribute the runner reads (tau_limit, decision_period) is unusable."""


def declared_limits(controller: Any) -> tuple[float, int]:
    """The controller's declared thrust limit and decision period, checked after reset."""
    limit = getattr(controller, "tau_limit", math.inf)
    if isinstance(limit, bool) or not isinstance(limit, (int, float, np.integer, np.floating)):
        raise BadDeclaration(f"tau_limit={limit!r}: must be a number > 0 (inf: no limit)")
    if not float(limit) > 0:
        raise BadDeclaration(f"tau_limit={limit!r}: must be a number > 0 (inf: no limit)")
    return float(limit), declared_period(controller)


def declared_period(controller: Any) -> int:
    """`decision_period` (1 when absent or None); 0, a fraction or text is refused: the
    compute-time statistics would silently count every step."""
    period = getattr(controller, "decision_period", None)
    if period is None:
        return 1
    if isinstance(period, bool) or not isinstance(period, (int, np.integer)) or period < 1:
        raise BadDeclaration(f"decision_period={period!r}: must be an integer >= 1")
    return int(period)


def declared_needs(controller: Any) -> tuple[bool, bool]:
    """(needs_oracle, needs_nominal_model), each True or False (absent: False). Anything else
    is refused: `needs_oracle = "no"` would otherwise read as true."""
    flags = []
    for attr in ("needs_oracle", "needs_nominal_model"):
        value = getattr(controller, attr, False)
        if not isinstance(value, (bool, np.bool_)):
            raise BadDeclaration(f"{attr}={value!r}: must be True or False")
        flags.append(bool(value))
    return flags[0], flags[1]
