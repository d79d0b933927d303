"""One statistic per quantity, for every report (the paper's compare, the beyond-the-paper grids
and a researcher's study): the 95% interval of a cell's mean, and the paired comparison of two
controllers on the same seeds.

A positive quantity (an RMS, an IAE, an energy, a settling time) is handled on the log scale,
so no interval can go below zero:
- the mean of a cell is the arithmetic mean of its seeds, and its interval is the t-interval on
  the log of the mean, with the delta-method standard error s / (x_bar sqrt(n)) of log x_bar:
      [x_bar exp(-h), x_bar exp(+h)],   h = t_{n-1} s / (x_bar sqrt(n)).
  It is positive, contains the mean, is wider above than below, and agrees with the plain
  t-interval to first order when the spread is small (h << 1);
- a paired comparison is the ratio a / b per seed, averaged on the log scale (the geometric
  mean of the ratios) with the t-interval of the mean log ratio, exponentiated; its p-value is
  the paired t-test on the logs (scipy.stats.ttest_rel(log a, log b), the same numbers).
A signed quantity (a difference that may be negative or zero, an overshoot that is often 0, a
share) stays linear: the plain t-interval of the mean, and the paired t-test on differences.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any, NamedTuple

import numpy as np
from scipy import special

METHOD = "t-interval on the log of the mean (delta method), exponentiated: cannot go below 0"
RATIO_METHOD = (
    "geometric mean of the per-seed ratios, 95% t-interval on the mean log ratio (exponentiated), "
    "two-sided paired t-test on the log ratios"
)
DIFFERENCE_METHOD = "mean per-seed difference, 95% t-interval, two-sided paired t-test"


def log_t_interval(values: Any, level: float = 0.95) -> tuple[float, float, float]:
    """(mean, lo, hi) of positive values; NaN bounds for fewer than 2 values or a mean <= 0."""
    x = np.asarray(values, float)
    x = x[np.isfinite(x)]
    if len(x) == 0:
        return math.nan, math.nan, math.nan
    mean = float(x.mean())
    if len(x) < 2 or mean <= 0:
        return mean, math.nan, math.nan
    se_log = float(x.std(ddof=1)) / (mean * math.sqrt(len(x)))
    h = float(t_quantile(0.5 + level / 2, len(x) - 1)) * se_log
    return mean, mean * math.exp(-h), mean * math.exp(h)


def linear_t_interval(values: Any, level: float = 0.95) -> tuple[float, float, float]:
    """Mean and the two-sided t-interval of the mean (NaN bounds for fewer than 2 values)."""
    x = np.asarray(values, float)
    x = x[np.isfinite(x)]
    if len(x) == 0:
        return math.nan, math.nan, math.nan
    mean = float(x.mean())
    if len(x) < 2:
        return mean, math.nan, math.nan
    half = float(t_quantile(0.5 + level / 2, len(x) - 1) * x.std(ddof=1) / math.sqrt(len(x)))
    return mean, mean - half, mean + half


def mean_interval(
    values: Any, positive: bool = True, level: float = 0.95
) -> tuple[float, float, float]:
    """The interval of a cell's mean, the one function every report calls: on the log scale
    for a positive metric (`log_t_interval`), linear for a signed one (`linear_t_interval`)."""
    return log_t_interval(values, level) if positive else linear_t_interval(values, level)


def mean_intervals(
    groups: Sequence[Any], positive: bool = True, level: float = 0.95
) -> list[tuple[float, float, float]]:
    """`mean_interval` of each group of values, the same numbers, with the numpy work done
    once per group size: the finite values of the groups with n of them are the rows of one
    (groups, n) array, and a mean or a standard deviation along a row is the one numpy
    computes on that row alone (the same pairwise sum); the last few scalar steps are the
    same Python arithmetic as `log_t_interval` / `linear_t_interval`."""
    finite = [x[np.isfinite(x)] for x in (np.asarray(g, float) for g in groups)]
    by_size: dict[int, list[int]] = {}
    for i, x in enumerate(finite):
        by_size.setdefault(len(x), []).append(i)
    out: list[tuple[float, float, float]] = [(math.nan, math.nan, math.nan)] * len(finite)
    for n, members in by_size.items():
        if n == 0:
            continue
        rows = np.stack([finite[i] for i in members])
        means = rows.mean(axis=1).tolist()
        if n < 2:
            for i, mean in zip(members, means, strict=True):
                out[i] = (mean, math.nan, math.nan)
            continue
        stds = rows.std(axis=1, ddof=1).tolist()
        t = float(t_quantile(0.5 + level / 2, n - 1))
        root = math.sqrt(n)
        for i, mean, std in zip(members, means, stds, strict=True):
            if not positive:
                half = float(t * std / root)
                out[i] = (mean, mean - half, mean + half)
            elif mean <= 0:
                out[i] = (mean, math.nan, math.nan)
            else:
                h = t * (std / (mean * root))
                out[i] = (mean, mean * math.exp(-h), mean * math.exp(h))
    return out


class Paired(NamedTuple):
    """A paired comparison of a with b over the seeds where both have a value.

    `estimate` is the geometric-mean ratio a / b (log scale) or the mean difference a - b
    (linear), `lo`/`hi` its 95% interval, `n` the pairs used, `n_better` the pairs where a beat
    b (lower or higher, as the metric says), `p_value` the two-sided paired t-test (NaN for
    fewer than 2 pairs; 1 when every pair is equal, 0 when every pair differs by the same
    amount)."""

    estimate: float
    lo: float
    hi: float
    n: int
    n_better: int
    p_value: float


def paired_log_ratio(
    values_a: Any, values_b: Any, lower_is_better: bool = True, level: float = 0.95
) -> Paired:
    """Ratio a / b per pair on the log scale (pairs where both are finite and > 0)."""
    a, b = _pairs(values_a, values_b)
    keep = (a > 0) & (b > 0)
    logs = np.log(a[keep]) - np.log(b[keep])
    better = int(np.sum(logs < 0)) if lower_is_better else int(np.sum(logs > 0))
    mean, lo, hi, p = _t_stats(logs, level)
    return Paired(math.exp(mean), math.exp(lo), math.exp(hi), len(logs), better, p)


def paired_difference(
    values_a: Any, values_b: Any, lower_is_better: bool = True, level: float = 0.95
) -> Paired:
    """Difference a - b per pair, linear (pairs where both are finite)."""
    a, b = _pairs(values_a, values_b)
    d = a - b
    better = int(np.sum(d < 0)) if lower_is_better else int(np.sum(d > 0))
    mean, lo, hi, p = _t_stats(d, level)
    return Paired(mean, lo, hi, len(d), better, p)


def paired(values_a: Any, values_b: Any, positive: bool, lower_is_better: bool = True) -> Paired:
    """`paired_log_ratio` for a positive metric, `paired_difference` for a signed one."""
    fn = paired_log_ratio if positive else paired_difference
    return fn(values_a, values_b, lower_is_better)


def _pairs(values_a: Any, values_b: Any) -> tuple[np.ndarray, np.ndarray]:
    a, b = np.asarray(values_a, float), np.asarray(values_b, float)
    if a.shape != b.shape:
        raise ValueError(f"paired values of different lengths: {a.shape} and {b.shape}")
    keep = np.isfinite(a) & np.isfinite(b)
    return a[keep], b[keep]


def _t_stats(d: np.ndarray, level: float) -> tuple[float, float, float, float]:
    """(mean, lo, hi, two-sided p) of the one-sample t-test of d against 0."""
    n = len(d)
    if n == 0:
        return math.nan, math.nan, math.nan, math.nan
    mean = float(d.mean())
    if n < 2:
        return mean, math.nan, math.nan, math.nan
    sd = float(d.std(ddof=1))
    se = sd / math.sqrt(n)
    half = float(t_quantile(0.5 + level / 2, n - 1)) * se
    if se == 0:
        return mean, mean, mean, 1.0 if mean == 0 else 0.0
    t = mean / se
    p = float(2.0 * special.stdtr(n - 1, -abs(t)))
    return mean, mean - half, mean + half, p


def t_quantile(q: Any, df: Any) -> Any:
    """Student's t quantile: scipy.stats.t.ppf(q, df) itself (the function it evaluates, the
    same numbers), without importing scipy.stats, which is most of a re-render's start-up."""
    return special.stdtrit(df, q)
