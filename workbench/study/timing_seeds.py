"""Which seeds the serial timing pass times, and its per-seed entries (workbench.study.timing).

The timed runs of a cell are distinct seeds of the cell, not repetitions of one: the first
`reps` seeds whose recorded accuracy run finished ok (a seed without a record counts as ok; a
seed whose run failed, diverged or was cut short is not replayed: it may hang, or end this
process), so the pass times as many runs as it has repetitions, one per seed. A cell with
fewer usable seeds than `reps` cycles through them (each seed's entry is then the mean over its
runs); a cell with none is timed as before on its first seed (a failed one is not replayed).

Each timed seed gives one entry: the mean wall time of its run's decision steps (us), the
thread CPU mean of the same steps, and its compute per simulated second with the holds
included (ms: every step's wall time summed over the run's duration) with the holds' part. The
report puts an interval over these entries and pairs them with the baseline's by seed
(`workbench.report.timing_seeds`).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

SEED_ENTRY_KEYS = (
    "decision_step_us",
    "decision_step_cpu_us",
    "per_sim_s_ms",
    "hold_per_sim_s_ms",
)
SEEDS_TEXT = (
    "the first `reps` seeds of each cell whose accuracy runs finished ok (cycled when it has "
    "fewer), one timed run each"
)


def timed_seeds(
    seeds: tuple[int, ...],
    run_ids: tuple[str, ...],
    reps: int,
    recorded: dict[str, dict[str, Any]] | None,
) -> list[tuple[int, str]]:
    """(seed, run id) of each of the `reps` timed runs, in order (see the module's docstring)."""
    pairs = list(zip(seeds, run_ids, strict=True))
    if not pairs:
        return []
    records = recorded or {}
    usable = [p for p in pairs if records.get(p[1], {}).get("status", "ok") == "ok"]
    if not usable:
        usable = pairs[:1]
    return [usable[i % len(usable)] for i in range(reps)]


def seed_entries(runs: list, seeds: list[int], period: int, duration: float) -> list[dict]:
    """One entry per distinct timed seed (in order of first appearance) from the timed runs
    (trace, stopwatch), with `runs` the number of timed runs it had."""
    by_seed: dict[int, list[dict[str, float]]] = {}
    for (_trace, watch), seed in zip(runs, seeds, strict=True):
        by_seed.setdefault(int(seed), []).append(_one(watch, period, duration))
    out = []
    for seed, values in by_seed.items():
        entry: dict[str, Any] = {"seed": seed, "runs": len(values)}
        for key in SEED_ENTRY_KEYS:
            entry[key] = _plain(float(np.mean([v[key] for v in values])))
        out.append(entry)
    return out


def _one(watch: Any, period: int, duration: float) -> dict[str, float]:
    wall = np.asarray(watch.wall_ns, np.int64)
    cpu = np.asarray(watch.cpu_ns, np.int64)
    holds = np.delete(wall, np.arange(0, len(wall), period))
    return {
        "decision_step_us": float(np.mean(wall[::period])) / 1e3 if len(wall) else math.nan,
        "decision_step_cpu_us": float(np.mean(cpu[::period])) / 1e3 if len(cpu) else math.nan,
        "per_sim_s_ms": float(wall.sum()) / 1e6 / duration,
        "hold_per_sim_s_ms": float(holds.sum()) / 1e6 / duration,
    }


def _plain(x: float) -> float | None:
    return x if math.isfinite(x) else None  # the document is JSON: NaN is stored as null


def replays_match(checks: list[bool | None]) -> bool | None:
    """Every timed seed's replay reproduced its recorded run (None: no record to check)."""
    known = [c for c in checks if c is not None]
    return None if not known else all(known)
