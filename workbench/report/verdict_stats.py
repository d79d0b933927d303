"""The statistics of a study's verdict: per comparison (a controller against the baseline on
the same scenario, sweep point and seeds) the paired ratio on the log scale, a paired t-test,
Holm's correction over the comparisons, and the number of seeds a difference would need.

Pure functions of numbers (no report, no store), so a test can check them against
`scipy.stats` and a hand computation.

- Ratio: the geometric mean of the per-seed ratios a_i / b_i, exp(mean log(a_i / b_i)), with
  the 95 % t-interval of the mean log ratio, exponentiated: positive, and symmetric on a log
  axis (a controller twice as good and one half as good are as far from 1).
- Test: the two-sided paired t-test on the logs (the same as `scipy.stats.ttest_rel(log a,
  log b)`), which compares geometric means.
- Correction: Holm's step-down method over a family of comparisons (the caller's family: all
  comparisons of one metric in a study), controlling the family-wise error rate at ALPHA.
- Seeds needed: the smallest number of seeds at which a paired t-test at level ALPHA / m (m the
  family size: Holm's strictest step) has POWER power if the true mean log ratio and its spread
  were the observed ones (noncentral t distribution). A rough guide, not a promise: both are
  estimates from the seeds run.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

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


@dataclass(frozen=True)
class Paired:
    """One comparison's numbers: n pairs with positive values on both sides."""

    n: int
    ratio: float  # geometric mean of the per-seed ratios
    lo: float  # 95 % interval of the ratio (NaN with fewer than 2 pairs)
    hi: float
    wins: int  # seeds where the controller's value is below the baseline's
    ties: int  # seeds with equal values
    mean_log: float
    sd_log: float
    p: float  # two-sided paired t-test on the logs (NaN with fewer than 2 pairs)


def paired(a: Any, b: Any, level: float = 0.95) -> Paired:
    """The comparison of values `a` (controller) with `b` (baseline), paired by position.
    Pairs with a non-finite or non-positive value (no log ratio) are dropped."""
    x, y = np.asarray(a, float), np.asarray(b, float)
    keep = np.isfinite(x) & np.isfinite(y) & (x > 0) & (y > 0)
    x, y = x[keep], y[keep]
    n = len(x)
    wins, ties = int(np.sum(x < y)), int(np.sum(x == y))
    if n == 0:
        return Paired(0, math.nan, math.nan, math.nan, 0, 0, math.nan, math.nan, math.nan)
    d = np.log(x) - np.log(y)
    m = float(d.mean())
    if n < 2:
        return Paired(n, math.exp(m), math.nan, math.nan, wins, ties, m, math.nan, math.nan)
    sd = float(d.std(ddof=1))
    half = float(t_quantile(0.5 + level / 2, n - 1)) * sd / math.sqrt(n)
    return Paired(
        n, math.exp(m), math.exp(m - half), math.exp(m + half), wins, ties, m, sd, t_test(m, sd, n)
    )


def t_test(mean: float, sd: float, n: int) -> float:
    """Two-sided p-value of a one-sample t-test of mean 0 (the paired test on differences).
    No spread: p = 1 if every difference is 0, else 0 (every seed moved the same way)."""
    if sd == 0:
        return 1.0 if mean == 0 else 0.0
    t = mean / (sd / math.sqrt(n))
    return float(2 * special.stdtr(n - 1, -abs(t)))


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
