"""Command-line checks made before anything is simulated or written.

Each raises a UserError naming the flag, the value and what is allowed, so a mistake costs one
line and no work: an output path that cannot be written is found before the first run, not
after the last one.
"""

from __future__ import annotations

import math
import os
import tempfile
from pathlib import Path

from workbench.errors import UserError
from workbench.study.settings import DEFAULT_RUN_DEADLINE_S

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


NAME_MAX = 255  # bytes in one path component on the usual file systems


def _writable_parent(flag: str, text: str, path: Path) -> None:
    """The nearest existing ancestor of `path` must be a directory we may create files in."""
    parent = path.parent
    while not parent.exists() and parent != parent.parent:
        parent = parent.parent
    if not parent.is_dir():
        raise UserError(f"{flag}={text!r}: {str(parent)!r} is not a directory")
    if not _can_create_in(parent):
        raise UserError(f"{flag}={text!r}: directory {str(parent)!r} is not writable")


def _can_create_in(directory: Path) -> bool:
    """Try it: permission bits say nothing for a privileged user or a read-only file system."""
    try:
        fd, probe = tempfile.mkstemp(dir=directory, prefix=".write-check-", suffix=".tmp")
    except OSError:
        return False
    os.close(fd)
    os.unlink(probe)
    return True


def out_dir(flag: str, text: str | None) -> Path:
    """A report directory: non-empty text, a writable directory or one that can be created."""
    if text is None or not text.strip():
        raise UserError(f"{flag}={text!r}: needs a directory path")
    path = Path(text)
    if path.exists():
        if not path.is_dir():
            raise UserError(f"{flag}={text!r}: exists and is not a directory")
        if not _can_create_in(path):
            raise UserError(f"{flag}={text!r}: directory is not writable")
        for sub in ("data", "data/runs", "data/traces", "figures", "tables"):
            inner = path / sub
            if inner.exists() and not (inner.is_dir() and _can_create_in(inner)):
                raise UserError(f"{flag}={text!r}: {sub}/ is not a writable directory")
        return path
    _writable_parent(flag, text, path)
    return path


def out_file(flag: str, text: str | None) -> Path:
    """A file to write: non-empty text, not a directory, in a writable (or creatable) place."""
    if text is None or not text.strip():
        raise UserError(f"{flag}={text!r}: needs a file path")
    path = Path(text)
    if path.is_dir() or text.endswith(("/", os.sep)):
        raise UserError(f"{flag}={text!r}: is a directory; give a file path (e.g. run.npz)")
    if len(os.fsencode(path.name)) > NAME_MAX:
        raise UserError(f"{flag}={text!r}: file name longer than {NAME_MAX} bytes")
    _writable_parent(flag, text, path)
    return path
