"""The batched plant's RK4 step, compiled (numba): B seeds x 3 axes in one loop.

With numpy, one RK4 step of B seeds is some forty array operations, each paying numpy's call
cost: for a 20-seed cell that cost, not the arithmetic, was half the batched loop. Compiled,
the step is the scalar arithmetic of `model.axis_rk4` and `model.Plant.advance`, operation for
operation and in the same order, so every seed's state is bit for bit its serial run's. numba
does not contract a multiply and an add into one fused operation unless told to (no fastmath
here), so the rounding is the serial one. This module is imported only when a batch runs: the
compile (cached on disk after the first) and numba's import stay off `run` and the CLI.
"""

from __future__ import annotations

import numba
import numpy as np


@numba.njit(cache=True)
def _axis(v: float, t: float, m: float, k: float, kq: float, dt: float, n: int):
    """`model.axis_rk4` n times under a held net force; (new v, summed displacement)."""
    half = 0.5 * dt
    sixth = dt / 6.0
    inv_m = 1.0 / m
    d = 0.0
    for _ in range(n):
        a1 = (t - (k + kq * abs(v)) * v) * inv_m
        v2 = v + half * a1
        a2 = (t - (k + kq * abs(v2)) * v2) * inv_m
        v3 = v + half * a2
        a3 = (t - (k + kq * abs(v3)) * v3) * inv_m
        v4 = v + dt * a3
        a4 = (t - (k + kq * abs(v4)) * v4) * inv_m
        new_v = v + sixth * (a1 + 2.0 * a2 + 2.0 * a3 + a4)
        d += sixth * (v + 2.0 * v2 + 2.0 * v3 + v4)
        v = new_v
    return v, d


# one signature, any memory layout ('A' arrays): one compile for every caller, done at import
# and cached on disk, never in the middle of a run
_ADVANCE_SIGNATURE = (
    "void(f8[:, :], f8[:, :], f8[:, :], f8[:], f8[:], f8[:], f8, i8, f8[:, :], f8, f8)"
)


@numba.njit(_ADVANCE_SIGNATURE, cache=True)
def advance_seeds(
    pos: np.ndarray,
    vel: np.ndarray,
    tau_net: np.ndarray,
    m: np.ndarray,
    k: np.ndarray,
    kq: np.ndarray,
    dt: float,
    n_substeps: int,
    cur: np.ndarray,
    c: float,
    s: float,
) -> None:  # pragma: no cover - compiled; tested through the batched runs
    """n_substeps RK4 steps of dt per seed, in place (`model.Plant.advance` per seed): vel
    (B, 3) relative body velocity, pos (B, 3) earth position, tau_net = tau - g held, cur
    (B, 3) the current in the body frame."""
    span = n_substeps * dt
    for j in range(vel.shape[0]):
        u, du = _axis(vel[j, 0], tau_net[j, 0], m[0], k[0], kq[0], dt, n_substeps)
        v, dv = _axis(vel[j, 1], tau_net[j, 1], m[1], k[1], kq[1], dt, n_substeps)
        w, dw = _axis(vel[j, 2], tau_net[j, 2], m[2], k[2], kq[2], dt, n_substeps)
        dx, dy, dz = du + cur[j, 0] * span, dv + cur[j, 1] * span, dw + cur[j, 2] * span
        vel[j, 0], vel[j, 1], vel[j, 2] = u, v, w
        x, y, z = pos[j, 0], pos[j, 1], pos[j, 2]
        pos[j, 0] = x + c * dx - s * dy
        pos[j, 1] = y + s * dx + c * dy
        pos[j, 2] = z + dz
