"""The mode a new file gets: what `open()` would give it (0o666 less the process's umask).
Atomic writes start from `tempfile.mkstemp`, which makes every file 0600 whatever the umask."""

from __future__ import annotations

import os
from pathlib import Path


def umask() -> int:
    """The process's umask, read without changing it where the system shows it."""
    status = Path("/proc/self/status")
    try:
        for line in status.read_text().splitlines():
            if line.startswith("Umask:"):
                return int(line.split()[1], 8)
    except (OSError, ValueError, IndexError):
        pass
    mask = os.umask(0o022)  # elsewhere: read it by setting it, and put it back at once
    os.umask(mask)
    return mask


def new_file_mode() -> int:
    return 0o666 & ~umask()
