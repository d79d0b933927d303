"""The paper's EnKF's moments and gains for a stack of steps, compiled (numba).

With the paper's forecast the gain depends only on the draws (controllers.estimators), so the
fast path computes, for each step, the means of its N process-noise and N measurement normals,
the scatter of the process-noise normals and the gain K = P^- (P^- + R)^-1. In numpy that was
a handful of stacked matmuls and an inverse per stack of steps, each making temporaries the
size of the draws: most of the filter's cost beyond the draws themselves. Compiled, a step is
one pass over its normals and a 3 x 3 solve.

The serial filter and the batched one call this same step function, seed by seed and step by
step with the same operations, so a seed's moments and gains are bit for bit the same in a
batch and alone. numba does not reorder nor fuse floating-point operations without fastmath
(not used here), so the sums run in member order. The module is imported when a filter is
built (`load`), so numba stays off the CLI's start-up and out of a run's reset.
"""

from __future__ import annotations

import numba
import numpy as np

from controllers.classic_enkf_kernel import _solve3

ROW = 15  # a step's row: mean_q (3), mean_r (3), gain (3 x 3, row-major)


@numba.njit(cache=True, error_model="numpy")
def _step_row(
    d: np.ndarray,
    sq: np.ndarray,
    sr: np.ndarray,
    r: np.ndarray,
    exact: np.ndarray,
    p: np.ndarray,
    s: np.ndarray,
    x: np.ndarray,
    row: np.ndarray,
) -> None:  # pragma: no cover - compiled; tested through the filter and the batched runs
    """One step's row from its draws d (2, N, 3): the means scaled by sqrt(Q) and sqrt(R), and
    the gain K = P S^-1 with P = S_q C S_q (C the normals' sample covariance, from their second
    moment about zero: (sum x x^T - N m m^T) / (N - 1)) and S = P + R; an `exact` axis
    (Q = R = 0) has P_aa = S_aa = 1, gain 1. p, s, x are (3, 3) scratch."""
    n = d.shape[1]
    m0 = m1 = m2 = 0.0
    w0 = w1 = w2 = 0.0
    c00 = c01 = c02 = c11 = c12 = c22 = 0.0
    for i in range(n):
        a0, a1, a2 = d[0, i, 0], d[0, i, 1], d[0, i, 2]
        m0 += a0
        m1 += a1
        m2 += a2
        c00 += a0 * a0
        c01 += a0 * a1
        c02 += a0 * a2
        c11 += a1 * a1
        c12 += a1 * a2
        c22 += a2 * a2
        w0 += d[1, i, 0]
        w1 += d[1, i, 1]
        w2 += d[1, i, 2]
    m0, m1, m2 = m0 / n, m1 / n, m2 / n
    row[0], row[1], row[2] = m0 * sq[0], m1 * sq[1], m2 * sq[2]
    row[3], row[4], row[5] = w0 / n * sr[0], w1 / n * sr[1], w2 / n * sr[2]
    k = n - 1
    p[0, 0] = (c00 - n * m0 * m0) / k * (sq[0] * sq[0])
    p[1, 1] = (c11 - n * m1 * m1) / k * (sq[1] * sq[1])
    p[2, 2] = (c22 - n * m2 * m2) / k * (sq[2] * sq[2])
    p[0, 1] = p[1, 0] = (c01 - n * m0 * m1) / k * (sq[0] * sq[1])
    p[0, 2] = p[2, 0] = (c02 - n * m0 * m2) / k * (sq[0] * sq[2])
    p[1, 2] = p[2, 1] = (c12 - n * m1 * m2) / k * (sq[1] * sq[2])
    for a in range(3):
        for c in range(3):
            s[a, c] = p[a, c]
        s[a, a] += r[a]
    for a in range(3):
        if exact[a]:
            p[a, a] = s[a, a] = 1.0
    _solve3(s, p, x)  # x = S^-1 P; the gain is K = P S^-1 = x^T (P, S symmetric)
    for a in range(3):
        for c in range(3):
            row[6 + 3 * a + c] = x[c, a]


@numba.njit(cache=True, error_model="numpy")
def stack_rows(
    draws: np.ndarray,
    sq: np.ndarray,
    sr: np.ndarray,
    r: np.ndarray,
    exact: np.ndarray,
    out: np.ndarray,
) -> None:  # pragma: no cover - compiled; tested through the filter
    """Rows (steps, ROW) of one filter's stack of steps, from its draws (steps, 2, N, 3)."""
    p, s, x = np.empty((3, 3)), np.empty((3, 3)), np.empty((3, 3))
    for t in range(draws.shape[0]):
        _step_row(draws[t], sq, sr, r, exact, p, s, x, out[t])


@numba.njit(cache=True, error_model="numpy")
def batch_rows(
    draws: np.ndarray,
    sq: np.ndarray,
    sr: np.ndarray,
    r: np.ndarray,
    exact: np.ndarray,
    out: np.ndarray,
) -> None:  # pragma: no cover - compiled; tested through the batched runs
    """Rows of B seeds' stacks, draws (B, steps, 2, N, 3) -> out (steps, ROW, B): seeds last,
    so a step's means and gains are contiguous (3, B) and (3, 3, B) blocks."""
    p, s, x = np.empty((3, 3)), np.empty((3, 3)), np.empty((3, 3))
    row = np.empty(ROW)
    for j in range(draws.shape[0]):
        for t in range(draws.shape[1]):
            _step_row(draws[j, t], sq, sr, r, exact, p, s, x, row)
            for c in range(ROW):
                out[t, c, j] = row[c]


def load() -> None:
    """Import numba and load (or compile) both kernels now, on tiny arrays of the types a filter
    passes: a filter calls this when it is built, so the one-time cost of a process falls on
    its construction, never inside a run's reset (which the run deadline bounds)."""
    draws, sq, exact = np.zeros((1, 1, 2, 2, 3)), np.ones(3), np.zeros(3, np.bool_)
    stack_rows(draws[0], sq, sq, sq, exact, np.empty((1, ROW)))
    batch_rows(draws, sq, sq, sq, exact, np.empty((1, ROW, 1)))
