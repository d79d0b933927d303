"""Intervals over the timed seeds and paired ratios, from the timing pass's per-seed entries.

Each timing row of the serial timing pass (workbench.study.timing, workbench.study.timing_seeds)
holds one entry per timed seed: the mean decision-step wall time (`decision_step_us`) and the
compute per simulated second with the holds included (`per_sim_s_ms`). Here the mean of a cell
gets the report's interval over those seeds (`intervals.mean_interval`, on the log scale: a time
is positive), and a controller is compared with the baseline by the paired ratio over the seeds
both timed (`intervals.paired_log_ratio`). A timing document written before the pass kept
per-seed entries has none: its cells show what they showed then, saying the interval is
unavailable.
"""

from __future__ import annotations

import math
from typing import Any

from workbench.report import intervals
from workbench.report.blocks import ci, fmt

DECISION = "decision_step_us"
PER_SECOND = "per_sim_s_ms"
NO_ENTRIES = "interval unavailable: a timing document without per-seed entries"
ONE_SEED = "one timed seed: no interval"
NAN3 = (math.nan, math.nan, math.nan)


def has_seeds(t: dict[str, Any] | None) -> bool:
    return bool(t and t.get("per_seed"))


def seed_values(t: dict[str, Any] | None, key: str) -> dict[int, float]:
    """{seed: value} of one per-seed quantity (empty for an old document or no timing)."""
    out: dict[int, float] = {}
    for entry in (t or {}).get("per_seed") or []:
        value = entry.get(key)
        out[int(entry["seed"])] = math.nan if value is None else float(value)
    return out


def seed_interval(t: dict[str, Any] | None, key: str) -> tuple[float, float, float]:
    """(mean, lo, hi) over the timed seeds: `intervals.mean_interval` (positive) on the stored
    per-seed values; NaN without per-seed entries, NaN bounds with one seed."""
    values = seed_values(t, key)
    return intervals.mean_interval(list(values.values()), positive=True) if values else NAN3


def paired_ratio(t: dict[str, Any] | None, base: dict[str, Any] | None, key: str):
    """`intervals.paired_log_ratio` of a cell against the baseline's cell over the seeds both
    timed (None when either has no per-seed entries)."""
    a, b = seed_values(t, key), seed_values(base, key)
    if not a or not b:
        return None
    common = [s for s in a if s in b]
    return intervals.paired_log_ratio([a[s] for s in common], [b[s] for s in common])


def interval_columns(t: dict[str, Any] | None, prefix: str, key: str) -> dict[str, float]:
    """The numeric columns of one interval: mean, lo, hi over the timed seeds, and their count
    (0 for an older document or no timing)."""
    mean, lo, hi = seed_interval(t, key)
    return {
        f"{prefix}_seed_mean": mean,
        f"{prefix}_seed_lo": lo,
        f"{prefix}_seed_hi": hi,
        f"{prefix}_seeds": len(seed_values(t, key)),
    }


def ratio_columns(pair: Any, prefix: str) -> dict[str, float]:
    """The numeric columns of one paired ratio (pairs -1: no per-seed entries to pair)."""
    if pair is None:
        return {f"{prefix}": math.nan, f"{prefix}_lo": math.nan, f"{prefix}_hi": math.nan,
                f"{prefix}_pairs": -1}  # fmt: skip
    return {
        f"{prefix}": pair.estimate,
        f"{prefix}_lo": pair.lo,
        f"{prefix}_hi": pair.hi,
        f"{prefix}_pairs": pair.n,
    }


def interval_text(r: Any, prefix: str, old: str) -> str:
    """'mean [lo, hi]' over the timed seeds from a row's `interval_columns`; for an older
    document `old` (what it showed before), saying the interval is unavailable; with one timed
    seed the mean, saying so."""
    if not r[f"{prefix}_seeds"]:
        return old if old == "-" else f"{old} ({NO_ENTRIES})"
    mean, lo, hi = (float(r[f"{prefix}_seed_{s}"]) for s in ("mean", "lo", "hi"))
    if math.isfinite(mean) and not math.isfinite(lo):
        return f"{fmt(mean)} ({ONE_SEED})"
    return ci(mean, lo, hi)


def ratio_text(r: Any, prefix: str, unpaired: float) -> str:
    """A paired ratio 'r [lo, hi] (n seeds)' from a row's `ratio_columns`; for an older
    document the unpaired ratio, saying so."""
    pairs = int(r[f"{prefix}_pairs"])
    if pairs < 0:
        if not math.isfinite(unpaired):
            return "-"
        return f"{fmt(unpaired)} (unpaired: a timing document without per-seed entries)"
    if pairs == 0:
        return "- (no seed timed in both)"
    text = ci(float(r[prefix]), float(r[f"{prefix}_lo"]), float(r[f"{prefix}_hi"]))
    return text + (f" ({pairs} seeds)" if pairs > 1 else f" ({ONE_SEED})")
