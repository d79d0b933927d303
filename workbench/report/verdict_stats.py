"""The statistics a study's verdict adds to the paired comparison of every report
(`workbench.report.intervals.paired`: the geometric-mean ratio with its log-scale interval and
the paired t-test on the log ratios, or the mean difference for a signed metric): Holm's
correction over the comparisons, and the number of seeds a difference would need.

Pure functions of numbers (no report, no store), so a test can check them against
`scipy.stats` and a hand computation.

- Correction: Holm's step-down method over a family of comparisons (the caller's family: all
  comparisons of one metric in a study), controlling the family-wise error rate at ALPHA.
- Seeds needed: the smallest number of seeds at which a paired t-test at level ALPHA / m (m the
  family size: Holm's strictest step) has POWER power if the true mean log ratio and its spread
  were the observed ones (noncentral t distribution). A rough guide, not a promise: both are
  estimates from the seeds run.
"""

from __future__ import annotations

import math

import numpy as np
from scipy import special

from workbench.report.intervals import t_quantile

ALPHA = 0.05
POWER = 0.8
MAX_SEEDS_NEEDED = 100_000  # beyond this the estimate says "more than"
METHOD = (
    "paired t-test on the log of the per-seed ratios, Holm's correction over the comparisons "
    f"of each metric (family-wise level {ALPHA:g})"
)


def holm(pvalues: list[float]) -> list[float]:
    """Holm-adjusted p-values in the input order; NaN stays NaN and is not counted in m."""
    p = np.asarray(pvalues, float)
    out = np.full(len(p), math.nan)
    idx = np.flatnonzero(np.isfinite(p))
    m = len(idx)
    running = 0.0
    for rank, i in enumerate(idx[np.argsort(p[idx], kind="stable")]):
        running = max(running, min(1.0, (m - rank) * float(p[i])))
        out[i] = running
    return out.tolist()


def power(effect: float, n: int, alpha: float) -> float:
    """Power of a two-sided one-sample t-test at level `alpha` with n values when the true
    mean / spread is `effect` (noncentral t)."""
    if n < 2:
        return 0.0
    df = n - 1
    crit = float(t_quantile(1 - alpha / 2, df))
    nc = effect * math.sqrt(n)
    return float(1 - special.nctdtr(df, nc, crit) + special.nctdtr(df, nc, -crit))


def seeds_needed(mean_log: float, sd_log: float, family: int) -> int | None:
    """The smallest seed count with POWER power at level ALPHA / family for the observed
    effect; None when it cannot be estimated (no spread, no effect, or fewer than 2 pairs);
    MAX_SEEDS_NEEDED + 1 when even that many would not do."""
    if not (math.isfinite(mean_log) and math.isfinite(sd_log)) or sd_log == 0 or mean_log == 0:
        return None
    effect = abs(mean_log) / sd_log
    alpha = ALPHA / max(1, family)
    if power(effect, MAX_SEEDS_NEEDED, alpha) < POWER:
        return MAX_SEEDS_NEEDED + 1
    lo, hi = 2, 2
    while power(effect, hi, alpha) < POWER:
        lo, hi = hi, hi * 2
    hi = min(hi, MAX_SEEDS_NEEDED)
    while lo < hi:  # power grows with n: the first n that reaches POWER
        mid = (lo + hi) // 2
        if power(effect, mid, alpha) >= POWER:
            hi = mid
        else:
            lo = mid + 1
    return lo
