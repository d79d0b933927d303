"""The batched TDC law's step, compiled (numba): eq. (18) for B seeds in one call.

`controllers.batch.BatchTDCLaw` in numpy was some twenty array operations per step on (B, 3)
arrays, each paying numpy's call cost: for a 20-seed cell that, not the arithmetic, was the
largest share of the batched loop. Here each element goes through the very operations of the
numpy form, in its order (numba neither reorders nor fuses floating-point operations without
fastmath, not used here), so every seed's numbers are unchanged, bit for bit. Imported when a
batched TDC law is built, so numba stays off the CLI's start-up.
"""

from __future__ import annotations

import numba
import numpy as np


@numba.njit(cache=True, inline="always")
def _a(base, kp, kd, eta_r, p, v_r, jv):  # pragma: no cover - compiled
    """base + Kp e + Kd e_dot for one axis, summed as numpy sums it."""
    return base + kp * (eta_r - p) + kd * (v_r - jv)


def constants(kp, kd, limit, c, s, T, gain, limited, literal) -> tuple:
    """`step`'s per-run constants as two arrays, (3, 3) gains and limit, and (6,) scalars (a
    call types a few arrays faster than many arguments; every value is exact in float64)."""
    axes = np.array([kp, kd, limit], dtype=float)
    return axes, np.array([c, s, T, gain, float(limited), float(literal)])


@numba.njit(cache=True)
def step(
    v, p, eta_r, v_r, a_r, v_r_next, axes, scalars, tau_prev, v_prev, tau, u, last_step, eta_hat,
):  # fmt: skip  # pragma: no cover - compiled; tested through the batched runs
    """One step of B seeds ((B, 3) arrays; `axes`, `scalars`: `constants`), into tau, u,
    last_step and eta_hat (B, 3): the element-wise arithmetic of BatchTDCLaw.step's numpy form
    (`literal`: the reading "literal", else "acceleration")."""
    kp, kd, limit = axes[0], axes[1], axes[2]
    c, s, T, gain = scalars[0], scalars[1], scalars[2], scalars[3]
    limited, literal = scalars[4] != 0.0, scalars[5] != 0.0
    identity = c == 1.0 and s == 0.0  # J = I: J v is v itself, as `_rotate`
    for j in range(v.shape[0]):
        v0, v1, v2 = v[j, 0], v[j, 1], v[j, 2]
        if identity:
            jv0, jv1, jv2 = v0, v1, v2
        else:
            jv0, jv1, jv2 = c * v0 - s * v1, s * v0 + c * v1, v2
        ref = v_r_next if literal else a_r
        a0 = _a(ref[j, 0], kp[0], kd[0], eta_r[j, 0], p[j, 0], v_r[j, 0], jv0)
        a1 = _a(ref[j, 1], kp[1], kd[1], eta_r[j, 1], p[j, 1], v_r[j, 1], jv1)
        a2 = _a(ref[j, 2], kp[2], kd[2], eta_r[j, 2], p[j, 2], v_r[j, 2], jv2)
        if literal:
            u0, u1, u2 = c * a0 + s * a1, c * a1 - s * a0, a2
        elif identity:
            u0, u1, u2 = v0 + T * a0, v1 + T * a1, v2 + T * a2
        else:
            u0, u1, u2 = v0 + T * (c * a0 + s * a1), v1 + T * (c * a1 - s * a0), v2 + T * a2
        u[j, 0], u[j, 1], u[j, 2] = u0, u1, u2
        last_step[j, 0], last_step[j, 1], last_step[j, 2] = T * jv0, T * jv1, T * jv2
        for i in range(3):
            t = tau_prev[j, i] + gain * (u[j, i] - 2.0 * v[j, i] + v_prev[j, i])
            if limited:  # np.minimum(np.maximum(t, -limit), limit): NaN stays NaN
                if t < -limit[i]:
                    t = -limit[i]
                if t > limit[i]:
                    t = limit[i]
            tau[j, i] = t
            eta_hat[j, i] = p[j, i] + last_step[j, i]
