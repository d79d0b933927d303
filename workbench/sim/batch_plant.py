"""The heading-hold plant and the noise streams of B seeds, as (B, 3) arrays.

`BatchPlant` is `model.Plant` (heading held) with a leading seed axis: the same scalar RK4 of
`model.axis_rk4`, operation for operation, so each seed's state is bit-for-bit the serial one.
`SeedNoise` draws each seed's process, measurement and current noise from that seed's own
streams (`runner.streams`), in the serial order and scaling, a chunk of steps at a time (a
Generator gives the same numbers drawn in chunks or all at once), so memory stays bounded for
any number of seeds.
"""

from __future__ import annotations

import math

import numpy as np

from workbench.sim.model import VehicleParams
from workbench.sim.scenario import Scenario

CHUNK = 512  # control steps of noise drawn at once per seed


class BatchPlant:
    """B true vehicles with heading held: earth position and relative body velocity (B, 3)."""

    def __init__(self, params: VehicleParams, b: int, psi_c: float, dt: float) -> None:
        params.validate()
        if params.has_yaw:
            raise ValueError("the batched plant holds heading; a yaw model runs per seed")
        self.dt = dt
        self.c, self.s = math.cos(psi_c), math.sin(psi_c)
        self.m = np.array([params.m_u, params.m_v, params.m_w])
        self.k = np.array([params.k_u, params.k_v, params.k_w])
        self.kq = np.array([params.k_uu, params.k_vv, params.k_ww])
        self.g = np.array([0.0, 0.0, -params.W])
        self.pos = np.zeros((b, 3))
        self.vel_rel = np.zeros((b, 3))
        self.cur = np.zeros((b, 3))

    def velocity(self) -> np.ndarray:
        """Velocity over ground in the body frame (relative + current), (B, 3)."""
        return self.vel_rel + self.cur

    def advance(self, tau: np.ndarray, n_substeps: int) -> None:
        """n_substeps RK4 steps of dt under the held command (B, 3): Plant.advance per seed."""
        dt = self.dt
        m, k, kq = self.m, self.k, self.kq
        inv_m = 1.0 / m
        tn = tau - self.g
        v = self.vel_rel
        d = np.zeros_like(v)
        for _ in range(n_substeps):
            a1 = (tn - (k + kq * np.abs(v)) * v) * inv_m
            v2 = v + 0.5 * dt * a1
            a2 = (tn - (k + kq * np.abs(v2)) * v2) * inv_m
            v3 = v + 0.5 * dt * a2
            a3 = (tn - (k + kq * np.abs(v3)) * v3) * inv_m
            v4 = v + dt * a3
            a4 = (tn - (k + kq * np.abs(v4)) * v4) * inv_m
            disp = dt / 6.0 * (v + 2.0 * v2 + 2.0 * v3 + v4)
            v = v + dt / 6.0 * (a1 + 2.0 * a2 + 2.0 * a3 + a4)
            d = d + disp
        d = d + self.cur * (n_substeps * dt)
        c, s = self.c, self.s
        pos = self.pos
        new = np.empty_like(pos)
        new[:, 0] = pos[:, 0] + c * d[:, 0] - s * d[:, 1]
        new[:, 1] = pos[:, 1] + s * d[:, 0] + c * d[:, 1]
        new[:, 2] = pos[:, 2] + d[:, 2]
        self.pos = new
        self.vel_rel = v


class SeedNoise:
    """Per-seed plant and sensor noise, step by step, exactly as `runner.run` draws it."""

    def __init__(self, scenario: Scenario, rngs: list[dict[str, np.random.Generator]]) -> None:
        self.rngs = rngs
        self.n = scenario.n_steps
        T = scenario.T
        mode = scenario.process_noise
        self.process = mode != "none"  # "none": the serial stream is drawn but never used
        self.q_scale = np.sqrt(scenario.noise.q_array) * (math.sqrt(T) if mode == "velocity" else 1.0)
        self.r_scale = np.sqrt(scenario.noise.r_array)
        base = np.asarray(scenario.current, float)
        self.has_current = bool(base.any()) or scenario.current_sigma != 0
        self.base = base
        self.gm_on = scenario.current_sigma > 0
        if self.gm_on:
            self.a = math.exp(-T / scenario.current_tau)
            self.b = scenario.current_sigma * math.sqrt(1.0 - self.a * self.a)
        self.gm = np.zeros((len(rngs), 3))
        self._start = -2 * CHUNK  # first step of the chunk held (none yet)
        self._meas = self._proc = self._cur = None

    def _fill(self, start: int) -> None:
        b = len(self.rngs)
        m = min(CHUNK, self.n + 1 - start)  # the current has n + 1 rows; the rest n
        std = np.empty((b, m, 3))
        for j, r in enumerate(self.rngs):
            r["measurement"].standard_normal(out=std[j, : max(0, min(m, self.n - start))])
        self._meas = std * self.r_scale
        if self.process:
            std = np.empty((b, m, 3))
            for j, r in enumerate(self.rngs):
                r["process"].standard_normal(out=std[j, : max(0, min(m, self.n - start))])
            self._proc = std * self.q_scale
        if self.has_current:
            draws = np.empty((b, m, 3))
            for j, r in enumerate(self.rngs):
                r["current"].standard_normal(out=draws[j])
            cur = np.empty((b, m, 3))
            for i in range(m):  # runner.current_series, seeds side by side
                cur[:, i] = self.base
                if self.gm_on:
                    cur[:, i] += self.gm
                    self.gm = self.a * self.gm + self.b * draws[:, i]
            self._cur = cur
        self._start = start

    def _row(self, k: int) -> int:
        if not self._start <= k < self._start + CHUNK:
            self._fill(k)
        return k - self._start

    def measurement(self, k: int) -> np.ndarray:
        i = self._row(k)  # first: it may draw the next chunk
        return self._meas[:, i]

    def process_noise(self, k: int) -> np.ndarray:
        i = self._row(k)  # first: it may draw the next chunk
        return self._proc[:, i]

    def current_earth(self, k: int) -> np.ndarray:
        """The earth-frame current at t_k (k = 0..n), (B, 3)."""
        i = self._row(k)  # first: it may draw the next chunk
        return self._cur[:, i]
