"""The TDC law's fast step fused with a gain-row estimator's update, compiled (numba).

With the EnKF's normals drawn, what is left of an EnKF-TDE step is some sixty float operations:
the filter's update from its step row (controllers.enkf_kernel: mean_q, mean_r, gain) and eq.
(15) + (18). In Python each is a boxed float and the step's reads and writes are attribute
look-ups, unpacks and list builds; compiled, the step is one call. The operations are those of
`TDCController._step_fast` and `EnKFEstimator.update_floats`, in their order (numba neither
reorders nor fuses floating-point operations without fastmath, not used here), so the numbers
are the plain-float path's bit for bit. Imported only by a law whose estimator offers
`gain_row` (the EnKF, which loads numba when it is built).
"""

from __future__ import annotations

import numba
import numpy as np

# the state vector `st`: the run's constants at 0..15 (cos psi_c, sin psi_c, T, M_RB / T, Kp (3),
# Kd (3), -tau_max (3), tau_max (3)), then what the law carries between steps
TAU, V_PREV, PREDICTION, ETA_HAT, LAST_STEP = 16, 19, 22, 25, 28
ESTIMATE = 31  # the step's eta_hat (before dead reckoning); its v_hat is V_PREV after it
SIZE = 34


@numba.njit(cache=True, error_model="numpy")
def step(
    z: np.ndarray,
    eta_r: np.ndarray,
    v_r: np.ndarray,
    a_r: np.ndarray,
    st: np.ndarray,
    rows: np.ndarray,
    i: int,
) -> None:  # pragma: no cover - compiled; tested through the law's runs
    """One step, in place: afterwards `st` holds the command at TAU, the estimate at ESTIMATE
    and V_PREV (no array made: numba's boxing of a new array costs more than the step). Row i
    of `rows` is the estimator's step (i = -1: its first step, v_hat = 0)."""
    c, s, T, g = st[0], st[1], st[2], st[3]
    b0, b1, b2 = st[PREDICTION], st[PREDICTION + 1], st[PREDICTION + 2]
    if i < 0:
        v0 = v1 = v2 = 0.0
    else:  # EnKFEstimator.update_floats with the `tde` forecast
        row = rows[i]
        f0, f1, f2 = b0 + row[0], b1 + row[1], b2 + row[2]
        i0, i1, i2 = z[0] + row[3] - f0, z[1] + row[4] - f1, z[2] + row[5] - f2
        v0 = f0 + (row[6] * i0 + row[7] * i1 + row[8] * i2)
        v1 = f1 + (row[9] * i0 + row[10] * i1 + row[11] * i2)
        v2 = f2 + (row[12] * i0 + row[13] * i1 + row[14] * i2)
    p0, p1, p2 = st[ETA_HAT], st[ETA_HAT + 1], st[ETA_HAT + 2]
    e0, e1, e2 = eta_r[0] - p0, eta_r[1] - p1, eta_r[2] - p2
    jv0, jv1 = c * v0 - s * v1, s * v0 + c * v1
    d0, d1, d2 = v_r[0] - jv0, v_r[1] - jv1, v_r[2] - v2
    a0 = a_r[0] + st[4] * e0 + st[7] * d0
    a1 = a_r[1] + st[5] * e1 + st[8] * d1
    a2 = a_r[2] + st[6] * e2 + st[9] * d2
    u0, u1, u2 = v0 + T * (c * a0 + s * a1), v1 + T * (c * a1 - s * a0), v2 + T * a2
    x0 = st[TAU] + g * (u0 - 2.0 * v0 + st[V_PREV])
    x1 = st[TAU + 1] + g * (u1 - 2.0 * v1 + st[V_PREV + 1])
    x2 = st[TAU + 2] + g * (u2 - 2.0 * v2 + st[V_PREV + 2])
    n0, n1, n2, l0, l1, l2 = st[10], st[11], st[12], st[13], st[14], st[15]
    x0 = n0 if n0 > x0 else x0  # the plain-float law's clip, NaN included
    x1 = n1 if n1 > x1 else x1
    x2 = n2 if n2 > x2 else x2
    st[TAU] = l0 if l0 < x0 else x0
    st[TAU + 1] = l1 if l1 < x1 else x1
    st[TAU + 2] = l2 if l2 < x2 else x2
    st[ESTIMATE], st[ESTIMATE + 1], st[ESTIMATE + 2] = p0, p1, p2
    st[V_PREV], st[V_PREV + 1], st[V_PREV + 2] = v0, v1, v2
    h0, h1, h2 = T * jv0, T * jv1, T * v2
    st[LAST_STEP], st[LAST_STEP + 1], st[LAST_STEP + 2] = h0, h1, h2
    st[ETA_HAT], st[ETA_HAT + 1], st[ETA_HAT + 2] = p0 + h0, p1 + h1, p2 + h2
    st[PREDICTION], st[PREDICTION + 1], st[PREDICTION + 2] = u0, u1, u2


def views(st: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Views of a step's command, eta_hat and v_hat in `st` (made once per run)."""
    return st[TAU : TAU + 3], st[ESTIMATE : ESTIMATE + 3], st[V_PREV : V_PREV + 3]


def load() -> None:
    """Load (or compile) the step now, on arrays of the types the law passes."""
    x, view = np.zeros(3), np.zeros(3)
    view.setflags(write=False)  # the runner's reference rows are read-only views
    step(x, view, view, view, np.zeros(SIZE), np.zeros((1, 15)), -1)
