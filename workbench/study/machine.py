"""The machine a timing pass ran on: other work while this process sleeps (/proc/stat,
/proc/loadavg), whether that made the machine look shared, and what makes two timing files
comparable (host, CPU, cores, interpreter)."""

from __future__ import annotations

import contextlib
import os
import platform
import time
from pathlib import Path
from typing import Any

from workbench.study.provenance import cpu_model

SAMPLE_S = 0.5  # idle sample of the machine's other work, before and after the pass
SHARED_BUSY_CORES = 0.25  # other work above this many cores' worth: the machine was shared


def _cpu_jiffies() -> tuple[int, int] | None:
    """(busy, total) jiffies of all cores since boot, from /proc/stat (None elsewhere)."""
    try:
        fields = Path("/proc/stat").read_text().splitlines()[0].split()[1:]
    except (OSError, IndexError):
        return None
    values = [int(v) for v in fields]
    idle = values[3] + (values[4] if len(values) > 4 else 0)  # idle + iowait
    return sum(values[:8]) - idle, sum(values[:8])


def machine_activity(sample_s: float = SAMPLE_S) -> dict[str, Any]:
    """Other work on the machine while this process sleeps for `sample_s`."""
    out: dict[str, Any] = {"load_1min": None, "runnable_tasks": None, "other_busy_cores": None}
    try:
        load = Path("/proc/loadavg").read_text().split()
        out["load_1min"] = float(load[0])
        out["runnable_tasks"] = int(load[3].split("/")[0]) - 1  # without this process
    except (OSError, IndexError, ValueError):
        with contextlib.suppress(OSError):
            out["load_1min"] = os.getloadavg()[0]
    before = _cpu_jiffies()
    time.sleep(sample_s)
    after = _cpu_jiffies()
    if before and after and after[1] > before[1]:
        busy = (after[0] - before[0]) / (after[1] - before[1])
        out["other_busy_cores"] = round(busy * (os.cpu_count() or 1), 3)
    return out


def looked_shared(activity: dict[str, Any]) -> bool | None:
    busy = activity.get("other_busy_cores")
    return None if busy is None else bool(busy >= SHARED_BUSY_CORES)


def machine_id() -> dict[str, Any]:
    """What makes two timing files comparable: the same host, CPU and interpreter."""
    return {
        "host": platform.node(),
        "cpu": cpu_model(),
        "cores": os.cpu_count(),
        "python": platform.python_version(),
    }
