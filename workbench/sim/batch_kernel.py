"""The batched plant's RK4 step, compiled (numba): B seeds x 3 axes in one loop.

With numpy, one RK4 step of B seeds is some forty array operations, each paying numpy's call
cost: for a 20-seed cell that cost, not the arithmetic, was half the batched loop. Compiled,
the step is the scalar arithmetic of `model.axis_rk4` and `model.Plant.advance`, operation for
operation and in the same order, so every seed's state is bit for bit its serial run's. numba
does not contract a multiply and an add into one fused operation unless told to (no fastmath
here), so the rounding is the serial one. This module is imported only when a batch runs, so
numba's import and the compile (once, then cached on disk) stay off `run` and the CLI.
"""

from __future__ import annotations

import numba
import numpy as np


@numba.njit(cache=True)
def advance_seeds(
    pos: np.ndarray,
    vel: np.ndarray,
    tau_net: np.ndarray,
    inv_m: np.ndarray,
    k: np.ndarray,
    kq: np.ndarray,
    dt: float,
    n_substeps: int,
    cur: np.ndarray,
    c: float,
    s: float,
    moved: np.ndarray,
) -> None:  # pragma: no cover - compiled; tested through the batched runs
    """n_substeps RK4 steps of dt per seed, in place (`model.Plant.advance` per seed): vel
    (B, 3) relative body velocity, pos (B, 3) earth position, tau_net = tau - g held, cur
    (B, 3) the current in the body frame, moved (B, 3) scratch for the displacement; each seed's
    own vehicle as inv_m = 1 / m, k, kq (B, 3) (seeds of one batch may have different plants).

    Every array is column-major, so one axis of all seeds is contiguous and the inner loop over
    seeds is vectorised (the same operations on each seed, so the same rounding as serial).
    """
    half = 0.5 * dt
    sixth = dt / 6.0
    span = n_substeps * dt
    b = vel.shape[0]
    for a in range(3):  # model.axis_rk4, n_substeps times, for every seed at once
        ka, kqa, ima = k[:, a], kq[:, a], inv_m[:, a]
        va, ta, da = vel[:, a], tau_net[:, a], moved[:, a]
        for j in range(b):
            da[j] = 0.0
        for _ in range(n_substeps):
            for j in range(b):
                v, t, kj, kqj, imj = va[j], ta[j], ka[j], kqa[j], ima[j]
                a1 = (t - (kj + kqj * abs(v)) * v) * imj
                v2 = v + half * a1
                a2 = (t - (kj + kqj * abs(v2)) * v2) * imj
                v3 = v + half * a2
                a3 = (t - (kj + kqj * abs(v3)) * v3) * imj
                v4 = v + dt * a3
                a4 = (t - (kj + kqj * abs(v4)) * v4) * imj
                va[j] = v + sixth * (a1 + 2.0 * a2 + 2.0 * a3 + a4)
                da[j] += sixth * (v + 2.0 * v2 + 2.0 * v3 + v4)
    for j in range(b):  # the current's drift, then J(psi_c) to the earth frame
        dx = moved[j, 0] + cur[j, 0] * span
        dy = moved[j, 1] + cur[j, 1] * span
        dz = moved[j, 2] + cur[j, 2] * span
        x, y, z = pos[j, 0], pos[j, 1], pos[j, 2]
        pos[j, 0] = x + c * dx - s * dy
        pos[j, 1] = y + s * dx + c * dy
        pos[j, 2] = z + dz
