"""The vehicle model and its integrator: order of accuracy, energy, terminal velocity."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from workbench.sim.model import (
    Plant,
    VehicleParams,
    axis_rk4,
    rhs_4dof,
    rk4_step,
    terminal_velocity,
)

P = VehicleParams()
AXES = [
    ("surge", P.m_u, P.k_u, P.k_uu, 0.0),
    ("sway", P.m_v, P.k_v, P.k_vv, 0.0),
    ("heave", P.m_w, P.k_w, P.k_ww, -P.W),
]


def _axis_error(dt: float, m: float, k: float, kq: float, tau: float, v0: float) -> float:
    """Error of RK4 on one axis at t = 2 s against a tight solve_ivp solution."""
    ref = solve_ivp(
        lambda t, x: [(tau - (k + kq * abs(x[0])) * x[0]) / m],
        (0.0, 2.0),
        [v0],
        rtol=1e-13,
        atol=1e-14,
        method="DOP853",
    ).y[0, -1]
    v = v0
    for _ in range(int(round(2.0 / dt))):
        v, _ = axis_rk4(v, tau, m, k, kq, dt)
    return abs(v - ref)


@pytest.mark.parametrize(("axis", "m", "k", "kq", "g"), AXES)
def test_rk4_is_fourth_order(axis, m, k, kq, g):
    # v stays positive, so |v| is smooth along the solution and RK4's order applies.
    errors = [_axis_error(dt, m, k, kq, 300.0 - g, 0.5) for dt in (0.2, 0.1, 0.05)]
    ratios = [errors[0] / errors[1], errors[1] / errors[2]]
    for r in ratios:
        assert 12.0 < r < 20.0, (axis, errors, ratios)


def test_rk4_4dof_with_yaw_is_fourth_order():
    p = VehicleParams(I_r=50.0, k_r=20.0, k_rr=40.0)
    tau = np.array([200.0, 50.0, 30.0, 60.0])  # r, v stay > 0: |.| stays smooth
    x0 = np.array([0, 0, 0, 0.1, 0.8, 0.3, 0.2, 0.4])

    def f(x):
        return rhs_4dof(p, x, tau)

    ref = solve_ivp(lambda t, x: f(x), (0, 1.0), x0, rtol=1e-13, atol=1e-14, method="DOP853")
    errs = []
    for dt in (0.02, 0.01, 0.005):
        x = x0.copy()
        for _ in range(int(round(1.0 / dt))):
            x = rk4_step(f, x, dt)
        errs.append(np.max(np.abs(x - ref.y[:, -1])))
    assert 12.0 < errs[0] / errs[1] < 20.0 and 12.0 < errs[1] / errs[2] < 20.0, errs


def test_plant_position_matches_rk4_on_the_coupled_system():
    """The scalar fast path integrates [p, v] exactly as RK4 on eqs. (1)-(2) does."""
    plant = Plant(P)
    plant.reset(nu0=np.array([0.3, -0.2, 0.1]))
    tau = np.array([120.0, -80.0, 40.0])
    plant.advance(tau, 7)
    x = np.concatenate([[0, 0, 0, 0], [0.3, -0.2, 0.1, 0]])
    for _ in range(7):
        x = rk4_step(lambda s: rhs_4dof(P, s, np.append(tau, 0.0)), x, 0.01)
    np.testing.assert_allclose(plant.eta, x[:3], rtol=0, atol=1e-13)
    np.testing.assert_allclose(plant.nu, x[4:7], rtol=0, atol=1e-13)


def test_drag_only_removes_energy():
    p = VehicleParams(W=0.0)
    rng = np.random.default_rng(3)
    for _ in range(20):
        plant = Plant(p)
        plant.reset(nu0=rng.normal(0, 2, 3))
        mass = p.mass()
        energy = [0.5 * float(np.sum(mass * plant.nu**2))]
        for _ in range(300):
            plant.advance(np.zeros(3), 1)
            energy.append(0.5 * float(np.sum(mass * plant.nu**2)))
        e = np.array(energy)
        assert np.all(np.diff(e) <= 1e-12), "kinetic energy increased under pure drag"
        assert e[-1] < 0.5 * e[0]


@pytest.mark.parametrize("tau", [-250.0, -40.0, 3.0, 100.0, 300.0])
def test_constant_tau_converges_to_terminal_velocity(tau):
    plant = Plant(P)
    plant.advance(np.full(3, tau), 20000)  # 200 s, far beyond every time constant
    for i, (_, _m, k, kq, g) in enumerate(AXES):
        expected = terminal_velocity(k, kq, tau - g)
        assert math.isclose(plant.nu[i], expected, rel_tol=1e-9, abs_tol=1e-12)
        # and the closed form solves the equilibrium equation
        assert math.isclose(k * expected + kq * expected * abs(expected), tau - g, abs_tol=1e-9)


def test_heading_rotates_the_earth_rate():
    psi = 0.4
    plant = Plant(P, psi_c=psi)
    plant.reset(nu0=np.array([1.0, 0.0, 0.0]))
    plant.advance(np.array([P.k_u + P.k_uu, 0.0, -P.W]), 100)  # holds u = 1 m/s exactly
    assert math.isclose(plant.eta[0], math.cos(psi), rel_tol=1e-9)
    assert math.isclose(plant.eta[1], math.sin(psi), rel_tol=1e-9)


def test_scaling_changes_only_the_plant_parameters():
    scaled = P.scaled(added_mass=2.0, drag=0.5, buoyancy=2.0)
    assert scaled.m == P.m
    assert math.isclose(scaled.m_u - P.m, 2 * (P.m_u - P.m))
    assert math.isclose(scaled.k_vv, 0.5 * P.k_vv) and scaled.W == 2 * P.W


@pytest.mark.parametrize(
    ("field", "value"), [("m_u", -1.0), ("k_v", -0.1), ("W", float("nan")), ("I_r", 5.0)]
)
def test_bad_vehicle_parameters_name_the_field(field, value):
    with pytest.raises(ValueError, match=field):
        VehicleParams(**{field: value}).validate()
