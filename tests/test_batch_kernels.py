"""The compiled parts of the batched loop against the forms they replace, bit for bit: the
TDC law's step (controllers.tdc_batch_kernel) against its numpy arithmetic, and the packed step core
(workbench.sim.batch_kernel.advance_packed) against the step core called as it is."""

from __future__ import annotations

import math

import numpy as np
import pytest

from controllers.tdc_batch_kernel import constants
from controllers.tdc_batch_kernel import step as tdc_step
from workbench.sim.batch_kernel import advance_packed, advance_seeds, pack_settings
from workbench.sim.step_core import Settings


def numpy_tdc(v, p, eta_r, v_r, a_r, v_r_next, kp, kd, tau_prev, v_prev, c, s, T, gain, limit,
              literal):  # fmt: skip
    """BatchTDCLaw.step's arithmetic in numpy, as it was written before it was compiled."""
    with np.errstate(all="ignore"):  # the rows hold inf and NaN on purpose
        return _numpy_tdc(v, p, eta_r, v_r, a_r, v_r_next, kp, kd, tau_prev, v_prev, c, s, T,
                          gain, limit, literal)  # fmt: skip


def _numpy_tdc(v, p, eta_r, v_r, a_r, v_r_next, kp, kd, tau_prev, v_prev, c, s, T, gain, limit,
               literal):  # fmt: skip
    identity = c == 1.0 and s == 0.0
    if identity:
        jv = v
    else:
        jv = np.empty_like(v)
        jv[:, 0] = c * v[:, 0] - s * v[:, 1]
        jv[:, 1] = s * v[:, 0] + c * v[:, 1]
        jv[:, 2] = v[:, 2]
    e = eta_r - p
    d = v_r - jv
    if not literal and identity:
        u = v + T * (a_r + kp * e + kd * d)
    elif not literal:
        a = a_r + kp * e + kd * d
        u = np.empty_like(v)
        u[:, 0] = v[:, 0] + T * (c * a[:, 0] + s * a[:, 1])
        u[:, 1] = v[:, 1] + T * (c * a[:, 1] - s * a[:, 0])
        u[:, 2] = v[:, 2] + T * a[:, 2]
    else:
        a = v_r_next + kp * e + kd * d
        u = np.empty_like(v)
        u[:, 0] = c * a[:, 0] + s * a[:, 1]
        u[:, 1] = c * a[:, 1] - s * a[:, 0]
        u[:, 2] = a[:, 2]
    tau = tau_prev + gain * (u - 2.0 * v + v_prev)
    if np.isfinite(limit).any():
        tau = np.minimum(np.maximum(tau, -limit), limit)
    last = T * jv
    return tau, u, last, p + last


def assert_bits(a: np.ndarray, b: np.ndarray, what: str) -> None:
    """The same float64 bit patterns (so -0.0 is not 0.0 and NaN equals NaN)."""
    a, b = np.ascontiguousarray(a, float), np.ascontiguousarray(b, float)
    assert a.shape == b.shape, what
    assert np.array_equal(a.view(np.int64), b.view(np.int64)), what


@pytest.mark.parametrize("psi", [0.0, 0.7])
@pytest.mark.parametrize("literal", [False, True])
@pytest.mark.parametrize("limited", [False, True])
def test_compiled_tdc_step_is_its_numpy_arithmetic_bit_for_bit(psi, literal, limited):
    """Random rows in the batch's layouts (seed-major views of axis-major storage, broadcast
    references), large values the limit clips, signed zeros, inf and NaN."""
    rng = np.random.default_rng(11)
    b = 37
    rows = [np.ascontiguousarray((rng.standard_normal((b, 3)) * 50).T).T for _ in range(6)]
    v, p, tau_prev, v_prev, a_r, v_r_next = rows
    v[0] = (-0.0, 0.0, -0.0)
    v[1, 0], p[2, 1], tau_prev[3, 2], v_prev[4, 0] = np.nan, np.inf, -np.inf, 1e300
    eta_r, v_r = (np.broadcast_to(rng.standard_normal(3), (b, 3)) for _ in range(2))
    kp, kd = rng.uniform(0.5, 40.0, 3), rng.uniform(0.5, 40.0, 3)
    limit = np.array([60.0, np.inf, 5.0]) if limited else np.full(3, np.inf)
    c, s, T = math.cos(psi), math.sin(psi), 0.01
    gain = 103.4 / T
    want = numpy_tdc(v, p, eta_r, v_r, a_r, v_r_next, kp, kd, tau_prev, v_prev, c, s, T, gain,
                     limit, literal)  # fmt: skip
    out = np.empty((4, 3, b)).transpose(0, 2, 1)
    axes, scalars = constants(kp, kd, limit, c, s, T, gain, limited, literal)
    tdc_step(v, p, eta_r, v_r, a_r, v_r_next, axes, scalars, tau_prev, v_prev, *out)
    for name, got, expected in zip(("tau", "u", "last_step", "eta_hat"), out, want, strict=True):
        assert_bits(got, expected, name)
    if limited:  # the limit did clip somewhere, so the clipping was exercised
        assert (np.abs(out[0][:, 2]) == 5.0).any()


def _step_args(rng: np.random.Generator, b: int):
    settings = Settings(b, 2, 0.005, math.cos(0.4), math.sin(0.4), 80.0, True, True, 3.0)
    plant = np.abs(rng.standard_normal((4, 3 * b))) + 0.1
    noise = [rng.standard_normal((6, 3 * b)) for _ in range(3)]  # proc, cur, meas blocks
    cmd = rng.standard_normal(3 * b) * 100
    pos, vel = rng.standard_normal(3 * b), rng.standard_normal(3 * b)
    return settings, plant, noise, cmd, pos, vel


def test_packed_step_core_is_the_step_core_bit_for_bit():
    rng = np.random.default_rng(3)
    b = 9
    settings, plant, (proc, cur, meas), cmd, pos, vel = _step_args(rng, b)
    ref = rng.standard_normal(3)
    live = np.ones(3 * b, dtype=bool)
    live[[2, 2 + b, 2 + 2 * b]] = False  # one lane held at rest
    i = 3
    outs = []
    for call in ("plain", "packed"):
        v = vel.copy()
        scratch = [np.empty(3 * b) for _ in range(2)]
        out = [np.empty(3 * b) for _ in range(3)]
        if call == "plain":
            rows = tuple(plant)
            n = advance_seeds(settings, rows, cmd, proc[i], cur[i], cur[i + 1], meas[i + 1], ref,
                              live, pos, v, *scratch, *out)  # fmt: skip
        else:
            n = advance_packed(pack_settings(settings), plant, cmd, proc, cur, meas, i, ref, live,
                               pos, v, *scratch, *out)  # fmt: skip
        outs.append((n, v, *out))
    assert outs[0][0] == outs[1][0]
    for name, a, b_ in zip(("vel", "pos", "nu", "z"), outs[0][1:], outs[1][1:], strict=True):
        assert_bits(a, b_, name)


def test_packed_step_core_refuses_a_running_lane_with_a_non_finite_command():
    """-1 and nothing moved when a running lane's command is NaN or inf; a held lane's
    non-finite command is no reason (it is replaced by zero)."""
    rng = np.random.default_rng(4)
    b = 5
    settings, plant, (proc, cur, meas), cmd, pos, vel = _step_args(rng, b)
    packed = pack_settings(settings)
    live = np.ones(3 * b, dtype=bool)
    for bad in (np.nan, np.inf, -np.inf):
        c = cmd.copy()
        c[1 + b] = bad  # lane 1, axis y
        v = vel.copy()
        out = [np.full(3 * b, 7.0) for _ in range(3)]
        n = advance_packed(packed, plant, c, proc, cur, meas, 0, np.zeros(3), live, pos, v,
                           np.empty(3 * b), np.empty(3 * b), *out)  # fmt: skip
        assert n == -1
        assert_bits(v, vel, "vel")
        for o in out:
            assert (o == 7.0).all()
        held = live.copy()
        held[[1, 1 + b, 1 + 2 * b]] = False
        n = advance_packed(packed, plant, c, proc, cur, meas, 0, np.zeros(3), held, pos, v,
                           np.empty(3 * b), np.empty(3 * b), *out)  # fmt: skip
        assert n >= 0
        assert np.isfinite(out[0]).all()
