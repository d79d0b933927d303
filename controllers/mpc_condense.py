"""The MPC's prediction model and condensed QP: everything fixed for a run, built once.

`discretise` gives the exact zero-order-hold model x+ = Ad x + Bd tau + cd over Ts for
x = [eta (earth); v (body)]; `condense` turns Np steps of it into the QP in the input moves that
`controllers.mpc` solves every decision (see that module's docstring for the formulation).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from controllers.base import NominalModel

# --- the model: exact ZOH discretisation ---------------------------------------------------------


@dataclass(frozen=True)
class AxisModel:
    """Per body axis: M v_dot = tau - K v - g (what the MPC believes)."""

    mass: np.ndarray
    drag: np.ndarray
    restoring: np.ndarray

    @staticmethod
    def from_nominal(nominal: NominalModel) -> AxisModel:
        return AxisModel(
            np.asarray(nominal.mass, float),
            np.asarray(nominal.linear_drag, float),
            np.asarray(nominal.restoring, float),
        )

    @staticmethod
    def rigid_body(m_rb: float) -> AxisModel:
        return AxisModel(np.full(3, float(m_rb)), np.zeros(3), np.zeros(3))


def zoh_integrals(a: np.ndarray, h: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """For v_dot = -a v + f (f constant over h): phi = e^{-ah}, e1 = int_0^h e^{-as} ds,
    e2 = int_0^h e1(s) ds, so v(h) = phi v + e1 f and the displacement is e1 v + e2 f.

    Series for small a h, where (1 - phi)/a and (h - e1)/a cancel catastrophically.
    """
    a = np.asarray(a, float)
    x = a * h
    small = np.abs(x) < 1e-3
    safe_a = np.where(small, 1.0, a)
    phi = np.exp(-x)
    e1_series = h * (1.0 - x / 2.0 + x * x / 6.0 - x**3 / 24.0)
    e2_series = h * h * (0.5 - x / 6.0 + x * x / 24.0 - x**3 / 120.0)
    e1 = np.where(small, e1_series, -np.expm1(-x) / safe_a)
    e2 = np.where(small, e2_series, (h - e1) / safe_a)
    return phi, e1, e2


def discretise(model: AxisModel, J: np.ndarray, h: float) -> tuple[np.ndarray, ...]:
    """x+ = Ad x + Bd tau + cd for x = [eta (earth); v (body)], exact for tau held over h."""
    a = model.drag / model.mass
    phi, e1, e2 = zoh_integrals(a, h)
    b = 1.0 / model.mass
    c = -model.restoring / model.mass
    Ad = np.eye(6)
    Ad[:3, 3:] = J * e1  # J @ diag(e1)
    Ad[3:, 3:] = np.diag(phi)
    Bd = np.zeros((6, 3))
    Bd[:3] = J * (e2 * b)
    Bd[3:] = np.diag(e1 * b)
    cd = np.concatenate([J @ (e2 * c), e1 * c])
    return Ad, Bd, cd


# --- the condensed QP ----------------------------------------------------------------------------


@dataclass
class CondensedMPC:
    """Everything that does not change between decisions: prediction matrices, P, A, and the
    affine map z -> [q; l; u]. `w` (the QP variable) is dU / scale, time-major (du_0 x, y, z, ...).
    """

    Ad: np.ndarray
    Bd: np.ndarray
    cd: np.ndarray
    Psi: np.ndarray  # (3Np, 6)   Y from x0
    Gamma: np.ndarray  # (3Np, 3) Y from tau_prev
    Theta: np.ndarray  # (3Np, 3Nc) Y from dU
    Cc: np.ndarray  # (3Np,)     Y from the restoring force
    Sr: np.ndarray  # (3Np, 9)   Yd from [eta_r, v_r, a_r]
    qw: float
    rw: float
    limit: float
    scale: float  # dU = scale * w
    norm: float  # objective divided by this
    P: np.ndarray
    A: np.ndarray
    G: np.ndarray  # (3Nc + 2 * 3Nc, 19): [q; l; u] = G @ z
    nc: int
    np_: int

    @property
    def n(self) -> int:
        return 3 * self.nc

    def zvec(self, x0, tau_prev, eta_r, v_r, a_r) -> np.ndarray:
        return np.concatenate([x0, tau_prev, eta_r, v_r, a_r, [1.0]])

    def free_error(self, x0, tau_prev, eta_r, v_r, a_r) -> np.ndarray:
        """Y - Yd with dU = 0 (the readable form of what G encodes)."""
        r = np.concatenate([eta_r, v_r, a_r])
        return self.Psi @ x0 + self.Gamma @ tau_prev + self.Cc - self.Sr @ r

    def qp_vectors(self, x0, tau_prev, eta_r, v_r, a_r) -> tuple[np.ndarray, ...]:
        """(q, l, u) of the scaled QP, written out (tests check G against this)."""
        f = self.free_error(x0, tau_prev, eta_r, v_r, a_r)
        q = 2.0 * self.scale * self.qw * (self.Theta.T @ f) / self.norm
        tiled = np.tile(tau_prev, self.nc)
        return q, (-self.limit - tiled) / self.scale, (self.limit - tiled) / self.scale

    def cost(self, dU: np.ndarray, x0, tau_prev, eta_r, v_r, a_r) -> float:
        e = self.free_error(x0, tau_prev, eta_r, v_r, a_r) + self.Theta @ dU
        return float(self.qw * e @ e + self.rw * dU @ dU)

    def predict(self, x0, tau_prev, dU) -> np.ndarray:
        """Predicted positions (Np, 3) by stepping the discrete model (independent of Theta)."""
        x = np.array(x0, float)
        tau = np.array(tau_prev, float)
        moves = np.asarray(dU, float).reshape(self.nc, 3)
        out = []
        for j in range(self.np_):
            if j < self.nc:
                tau = tau + moves[j]
            x = self.Ad @ x + self.Bd @ tau + self.cd
            out.append(x[:3].copy())
        return np.array(out)


def condense(
    Ad: np.ndarray,
    Bd: np.ndarray,
    cd: np.ndarray,
    ts: float,
    np_: int,
    nc: int,
    qw: float,
    rw: float,
    limit: float,
    preview: str = "taylor",
) -> CondensedMPC:
    """Build the condensed QP (done once per run)."""
    C = np.hstack([np.eye(3), np.zeros((3, 3))])
    powers = [np.eye(6)]
    for _ in range(np_):
        powers.append(Ad @ powers[-1])
    Psi = np.zeros((3 * np_, 6))
    Gamma = np.zeros((3 * np_, 3))
    Theta = np.zeros((3 * np_, 3 * nc))
    Cc = np.zeros(3 * np_)
    Sr = np.zeros((3 * np_, 9))
    eye = np.eye(3)
    for j in range(1, np_ + 1):
        rows = slice(3 * (j - 1), 3 * j)
        Psi[rows] = C @ powers[j]
        for i in range(j):  # input u_i acts over step i, seen at step j through Ad^(j-1-i)
            m_ji = C @ powers[j - 1 - i] @ Bd
            Gamma[rows] += m_ji
            Cc[rows] += C @ powers[j - 1 - i] @ cd
            for move in range(min(i, nc - 1) + 1):
                Theta[rows, 3 * move : 3 * move + 3] += m_ji
        tj = j * ts
        Sr[rows, 0:3] = eye
        if preview == "taylor":
            Sr[rows, 3:6] = tj * eye
            Sr[rows, 6:9] = 0.5 * tj * tj * eye
    scale = limit
    H = 2.0 * scale * scale * (qw * Theta.T @ Theta + rw * np.eye(3 * nc))
    norm = float(np.mean(np.diag(H)))
    P = H / norm
    P = 0.5 * (P + P.T)
    A = np.kron(np.tril(np.ones((nc, nc))), eye)
    n = 3 * nc
    G = np.zeros((3 * n, 19))
    lin = 2.0 * scale * qw * Theta.T / norm  # q = lin @ f
    G[:n, 0:6] = lin @ Psi
    G[:n, 6:9] = lin @ Gamma
    G[:n, 9:18] = -lin @ Sr
    G[:n, 18] = lin @ Cc
    tile = np.tile(eye, (nc, 1))
    G[n : 2 * n, 6:9] = -tile / scale
    G[n : 2 * n, 18] = -limit / scale
    G[2 * n :, 6:9] = -tile / scale
    G[2 * n :, 18] = limit / scale
    return CondensedMPC(
        Ad, Bd, cd, Psi, Gamma, Theta, Cc, Sr, qw, rw, limit, scale, norm, P, A, G, nc, np_
    )


def input_unit(weight_scaling: str, tau_limit: float) -> float:
    """The force (N) that counts as one unit of input move in the cost (see module docstring)."""
    key = str(weight_scaling).strip().lower()
    if key == "si":
        return 1.0
    if key == "normalized":
        return tau_limit
    if key == "span":
        return 2.0 * tau_limit
    value = float(key)  # ValueError for anything else
    if not (math.isfinite(value) and value > 0):
        raise ValueError(weight_scaling)
    return value


def build_condensed(opts: Any, model: AxisModel, J: np.ndarray, limit: float) -> CondensedMPC:
    """The condensed QP an options object asks for."""
    Ad, Bd, cd = discretise(model, J, opts.ts)
    unit = input_unit(opts.weight_scaling, opts.tau_limit)
    return condense(
        Ad,
        Bd,
        cd,
        opts.ts,
        opts.horizon,
        opts.control_horizon,
        opts.qc,
        opts.rc / unit**2,
        limit,
        opts.reference_preview,
    )
