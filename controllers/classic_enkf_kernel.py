"""One analysis step of the classic model-based EnKF, compiled (numba), for B seeds at once.

With numpy, a step of N = 100 members is some sixty array operations (the RK4 forecast, the
sample covariance, a 3 x 3 solve, the update), each paying numpy's call cost: for the batches of
a few seeds that the beyond-the-paper cells run, that cost, not the arithmetic, was most of the
accuracy pass. Compiled, the step is a few loops over members and axes.

The serial filter (B = 1) and the batched one call this same function, seed by seed with the
same operations, so a seed's numbers are bit for bit the same in a batch and alone. numba does
not contract a multiply and an add into a fused operation without fastmath (not used here);
its numpy error model makes a division by zero inf or NaN, as numpy does, not an exception.
The module is imported when a classic filter is reset, so numba stays off the CLI's start-up.
"""

from __future__ import annotations

import numba
import numpy as np


@numba.njit(cache=True, error_model="numpy")
def _solve3(s: np.ndarray, p: np.ndarray, x: np.ndarray) -> None:  # pragma: no cover - compiled
    """x = s^-1 p for 3 x 3 s (Gaussian elimination with partial pivoting, s and p destroyed).
    A singular s (a zero pivot) gives inf/NaN gains: the law's command is then non-finite and
    the run is recorded as failed at that step."""
    for col in range(3):
        piv = col
        for row in range(col + 1, 3):
            if abs(s[row, col]) > abs(s[piv, col]):
                piv = row
        if piv != col:
            for c in range(3):
                s[col, c], s[piv, c] = s[piv, c], s[col, c]
                p[col, c], p[piv, c] = p[piv, c], p[col, c]
        for row in range(col + 1, 3):
            f = s[row, col] / s[col, col]
            for c in range(col, 3):
                s[row, c] -= f * s[col, c]
            for c in range(3):
                p[row, c] -= f * p[col, c]
    for row in range(2, -1, -1):
        for c in range(3):
            acc = p[row, c]
            for k in range(row + 1, 3):
                acc -= s[row, k] * x[k, c]
            x[row, c] = acc / s[row, row]


@numba.njit(cache=True, error_model="numpy")
def nominal_forecast(
    v: np.ndarray,
    tau: np.ndarray,
    net_offset: np.ndarray,
    inv_mass: np.ndarray,
    lin: np.ndarray,
    quad: np.ndarray,
    h: float,
    n_sub: int,
    out: np.ndarray,
) -> None:  # pragma: no cover - compiled; tested through the filter
    """Rows of v (M, 3) through the nominal per-axis model over one control period with tau
    (3,) held: RK4 in n_sub steps of h, net = (tau - restoring) / mass, written to out (M, 3).
    The filter's forecast (before the process noise), and what `propagate` shows of it."""
    half = 0.5 * h
    sixth = h / 6.0
    for a in range(3):
        net = (tau[a] - net_offset[a]) * inv_mass[a]
        la, qa = lin[a], quad[a]
        for i in range(v.shape[0]):
            x = v[i, a]
            for _ in range(n_sub):
                a1 = net - (la + qa * abs(x)) * x
                w = x + half * a1
                a2 = net - (la + qa * abs(w)) * w
                w = x + half * a2
                a3 = net - (la + qa * abs(w)) * w
                w = x + h * a3
                a4 = net - (la + qa * abs(w)) * w
                x = x + sixth * (a1 + a4 + 2.0 * (a2 + a3))
            out[i, a] = x


@numba.njit(cache=True, error_model="numpy")
def classic_enkf_step(
    members: np.ndarray,
    tau: np.ndarray,
    q_draw: np.ndarray,
    r_draw: np.ndarray,
    z: np.ndarray,
    net_offset: np.ndarray,
    inv_mass: np.ndarray,
    lin: np.ndarray,
    quad: np.ndarray,
    r: np.ndarray,
    exact: np.ndarray,
    h: float,
    n_sub: int,
    v_hat: np.ndarray,
) -> None:  # pragma: no cover - compiled; tested through the filter and the batched runs
    """Forecast, assimilate and average, per seed j, in place: members (B, N, 3) become the
    analysed ensemble, v_hat (B, 3) its mean.

    Forecast: each member through the nominal per-axis model, RK4 in n_sub steps of h with
    tau[j] held (net = (tau - restoring) / mass), plus q_draw[j] (already scaled). Analysis:
    K = P (P + R)^-1 with P the sample covariance (1/(N-1)); an `exact` axis (Q = R = 0) has
    gain 1 on itself and 0 elsewhere; members += (z[j] + r_draw[j] - forecast) K^T.
    """
    b, n = members.shape[0], members.shape[1]
    inv_n = 1.0 / n
    inv_n1 = 1.0 / (n - 1)
    f = np.empty((n, 3))
    mean = np.empty(3)
    p = np.empty((3, 3))
    s = np.empty((3, 3))
    x = np.empty((3, 3))
    for j in range(b):
        nominal_forecast(members[j], tau[j], net_offset, inv_mass, lin, quad, h, n_sub, f)
        for i in range(n):
            for a in range(3):
                f[i, a] += q_draw[j, i, a]
        for a in range(3):
            acc = 0.0
            for i in range(n):
                acc += f[i, a]
            mean[a] = acc * inv_n
        for a in range(3):
            for c in range(a, 3):
                acc = 0.0
                for i in range(n):
                    acc += (f[i, a] - mean[a]) * (f[i, c] - mean[c])
                p[a, c] = p[c, a] = acc * inv_n1
        for a in range(3):
            for c in range(3):
                s[a, c] = p[a, c]
            s[a, a] += r[a]
        for a in range(3):
            if exact[a]:
                for c in range(3):
                    p[a, c] = p[c, a] = s[a, c] = s[c, a] = 0.0
                p[a, a] = s[a, a] = 1.0
        _solve3(s, p, x)  # x = S^-1 P; the gain is K = P S^-1 = x^T (P, S symmetric)
        for a in range(3):
            mean[a] = 0.0
        for i in range(n):
            i0 = z[j, 0] + r_draw[j, i, 0] - f[i, 0]
            i1 = z[j, 1] + r_draw[j, i, 1] - f[i, 1]
            i2 = z[j, 2] + r_draw[j, i, 2] - f[i, 2]
            for a in range(3):
                m = f[i, a] + (x[0, a] * i0 + x[1, a] * i1 + x[2, a] * i2)
                members[j, i, a] = m
                mean[a] += m
        for a in range(3):
            v_hat[j, a] = mean[a] * inv_n
