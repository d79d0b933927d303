"""Files written atomically (temporary file in the same directory + rename), and the leftovers
of interrupted writes: readers never see a partial file. A temporary file's name carries its
writer's pid (`.<name>.<pid>.<random>.tmp`), so a later run removes those whose writer is gone
and never one that a live process is still writing."""

from __future__ import annotations

import os
import re
import tempfile
import time
from collections.abc import Iterable
from pathlib import Path

from workbench.sim.filemode import new_file_mode

TMP_SUFFIX = ".tmp"
_TMP_PID = re.compile(r"^\..+\.(\d+)\.[^.]+\.tmp$")
UNTAGGED_TMP_AGE_S = 3600.0  # a temporary file without a pid is stale after an hour


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # exists, owned by someone else
        return True
    return True


def is_stale_temporary(path: Path, now: float | None = None) -> bool:
    """A leftover of an interrupted atomic write: its writer's pid is gone (or, for a name
    without a pid, it is older than UNTAGGED_TMP_AGE_S)."""
    if not path.name.endswith(TMP_SUFFIX) or not path.is_file():
        return False
    m = _TMP_PID.match(path.name)
    if m is not None:
        return int(m.group(1)) != os.getpid() and not _alive(int(m.group(1)))
    try:
        age = (time.time() if now is None else now) - path.stat().st_mtime
    except OSError:
        return False
    return age > UNTAGGED_TMP_AGE_S


def atomic_write_text(path: Path, text: str) -> None:
    """Write text via a temporary file + rename (readers never see a partial file)."""
    atomic_write_bytes(path, text.encode("utf-8"))


def atomic_write_bytes(path: Path, data: bytes) -> None:
    atomic_write_chunks(path, (data,))


def atomic_write_chunks(path: Path, chunks: Iterable[bytes]) -> None:
    """Write the chunks in order, atomically: a file bigger than memory needs to hold."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(
        dir=path.parent, prefix=f".{path.name}.{os.getpid()}.", suffix=TMP_SUFFIX
    )
    try:
        os.fchmod(fd, new_file_mode())  # mkstemp makes 0600; a report follows the umask
        with os.fdopen(fd, "wb") as fh:
            for data in chunks:
                fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)
