"""A full disk (or a spent quota) while results are written: one line naming the file and
that the device is full, never a traceback and never "damaged"."""

from __future__ import annotations

import contextlib
import errno
import sqlite3
from collections.abc import Callable, Iterator

FULL_ERRNOS = frozenset({errno.ENOSPC, errno.EDQUOT})
SQLITE_FULL = getattr(sqlite3, "SQLITE_FULL", 13)


def out_of_space(exc: BaseException) -> bool:
    """Whether `exc` says the device (or the user's quota) is full."""
    if isinstance(exc, OSError):
        return exc.errno in FULL_ERRNOS
    if isinstance(exc, sqlite3.Error):
        code = getattr(exc, "sqlite_errorcode", None)
        return code == SQLITE_FULL or "disk is full" in str(exc)
    return False


def space_text(where: object, exc: BaseException) -> str:
    """`where` and what the device said, e.g. 'DIR: no space left on the device (...)'."""
    said = getattr(exc, "strerror", None) or str(exc).splitlines()[0]
    return f"{where}: no space left on the device ({said}); free some space"


@contextlib.contextmanager
def on_full_disk(where: object, error: Callable[[str], BaseException]) -> Iterator[None]:
    """Inside: a full disk raises `error(text)` (the engine's RunsInterrupted, with the runs
    saved before it, so `--resume` goes on) instead of an OSError or sqlite3 traceback."""
    try:
        yield
    except (OSError, sqlite3.Error) as exc:
        if not out_of_space(exc):
            raise
        raise error(space_text(where, exc)) from None
