"""Command-line checks made before anything is simulated or written.

Each raises a UserError naming the flag, the value and what is allowed, so a mistake costs one
line and no work: an output path that cannot be written is found before the first run, not
after the last one. The run flags and the report directory are checked by
`workbench.study.settings` (the same checks for every entry point); what is left here is the
`run` command's own.
"""

from __future__ import annotations

import math
import os
from pathlib import Path

from workbench.errors import UserError
from workbench.study.settings import DEFAULT_RUN_DEADLINE_S, check_writable_parent

# `run` takes the same default run deadline as `compare` and `study` (workbench.study.settings)
RUN_DEADLINE_S = DEFAULT_RUN_DEADLINE_S


def budget_ms(flag: str, value: float | None) -> float | None:
    """A per-step time limit in ms: a finite number > 0, or None (no limit)."""
    if value is None:
        return None
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise UserError(f"{flag}={value!r}: allowed a number > 0")
    if not math.isfinite(value) or value <= 0:
        raise UserError(f"{flag}={value!r}: allowed a number > 0")
    return float(value)


def out_file(flag: str, text: str | None) -> Path:
    """A file to write: non-empty text, not a directory, in a writable (or creatable) place."""
    if text is None or not text.strip():
        raise UserError(f"{flag}={text!r}: needs a file path")
    path = Path(text)
    if path.is_dir() or text.endswith(("/", os.sep)):
        raise UserError(f"{flag}={text!r}: is a directory; give a file path (e.g. run.npz)")
    check_writable_parent(flag, text, path)
    return path
