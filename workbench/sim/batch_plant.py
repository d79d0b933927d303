"""The heading-hold plant and the noise streams of B seeds, as (B, 3) arrays.

`BatchPlant` is `model.Plant` (heading held) with a leading seed axis: the same scalar RK4 of
`model.axis_rk4`, operation for operation (compiled, in `batch_kernel`), so each seed's state
is bit-for-bit the serial one.
`SeedNoise` draws each seed's process, measurement and current noise from that seed's own
streams (`runner.streams`), in the serial order and scaling, a chunk of steps at a time (a
Generator gives the same numbers drawn in chunks or all at once), so memory stays bounded for
any number of seeds.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from workbench.sim.model import VehicleParams
from workbench.sim.scenario import Scenario

CHUNK = 512  # control steps of noise drawn at once per seed


class BatchPlant:
    """B true vehicles with heading held: earth position and relative body velocity (B, 3).

    `params` is one vehicle for every seed, or one per seed: seeds of one batch may have
    different plants (a sweep of added mass, drag or buoyancy), each integrated as its own.
    """

    def __init__(
        self, params: VehicleParams | Sequence[VehicleParams], b: int, psi_c: float, dt: float
    ) -> None:
        lanes = [params] * b if isinstance(params, VehicleParams) else list(params)
        if len(lanes) != b:
            raise ValueError(f"{len(lanes)} vehicles for a batch of {b} seeds")
        for p in {id(p): p for p in lanes}.values():
            p.validate()
            if p.has_yaw:
                raise ValueError("the batched plant holds heading; a yaw model runs per seed")
        self.dt = dt
        self.c, self.s = math.cos(psi_c), math.sin(psi_c)
        # per seed, column-major (B, 3): the compiled loop's layout
        m = _lane_rows(lanes, lambda p: (p.m_u, p.m_v, p.m_w))
        self.inv_m = np.asfortranarray(1.0 / m)  # model.axis_rk4's 1.0 / m, seed by seed
        self.k = _lane_rows(lanes, lambda p: (p.k_u, p.k_v, p.k_w))
        self.kq = _lane_rows(lanes, lambda p: (p.k_uu, p.k_vv, p.k_ww))
        self.g = _lane_rows(lanes, lambda p: (0.0, 0.0, -p.W))
        self.pos = seed_rows(b)
        self.vel_rel = seed_rows(b)
        self.cur = seed_rows(b)  # the current in the body frame, set by the runner (else 0)
        # numba is imported (and the compiled step loaded) only when a batch runs
        from workbench.sim.batch_kernel import advance_seeds

        self._advance = advance_seeds
        self._moved = seed_rows(b)

    def velocity(self) -> np.ndarray:
        """Velocity over ground in the body frame (relative + current), (B, 3)."""
        return self.vel_rel + self.cur

    def advance(self, tau: np.ndarray, n_substeps: int) -> None:
        """n_substeps RK4 steps of dt under the held command (B, 3): Plant.advance per seed,
        bit for bit (the compiled loop of `batch_kernel`), updating pos and vel_rel in place."""
        # column-major throughout (the compiled loop's layout: one compile, vectorised)
        self.vel_rel = np.asfortranarray(self.vel_rel)
        self._advance(
            self.pos, self.vel_rel, np.subtract(tau, self.g, order="F"), self.inv_m, self.k,
            self.kq, self.dt, int(n_substeps), np.asfortranarray(self.cur), self.c, self.s,
            self._moved,
        )  # fmt: skip


def _lane_rows(lanes: Sequence[VehicleParams], row) -> np.ndarray:
    """One row of three parameters per seed, column-major (B, 3)."""
    return np.asfortranarray(np.array([row(p) for p in lanes], dtype=float).reshape(-1, 3))


def seed_rows(b: int) -> np.ndarray:
    """A zero (B, 3) array stored axis-major (the transpose of a C-ordered (3, B)).

    numpy broadcasts a (3,) constant over such an array with its inner loop along the B seeds;
    over a C-ordered (B, 3) the inner loop has length 3 and costs several times more. Every
    (B, 3) array of the batched loop is laid out so; elementwise results keep the layout.
    """
    return np.zeros((3, b)).T


class SeedNoise:
    """Per-seed plant and sensor noise, step by step, exactly as `runner.run` draws it.

    Held seed-major (B, steps, 3), as each seed's stream yields them; a step is a (B, 3) view.
    """

    def __init__(self, scenario: Scenario, rngs: list[dict[str, np.random.Generator]]) -> None:
        self.rngs = rngs
        self.n = scenario.n_steps
        T = scenario.T
        mode = scenario.process_noise
        self.mode = mode  # "none": the serial stream is drawn but never used, so not drawn here
        self.q_scale = np.sqrt(scenario.noise.q_array) * (
            math.sqrt(T) if mode == "velocity" else 1.0
        )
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
        self._meas = self._proc = self._cur = np.zeros((0, 0, 3))
        self._draws: np.ndarray | None = None  # one buffer of normals, reused chunk after chunk

    def _normals(self, stream: str, m: int) -> np.ndarray:
        """The next m steps of standard normals of one stream, every seed: (B, m, 3)."""
        if self._draws is None or self._draws.shape[1] < m:
            self._draws = np.empty((len(self.rngs), m, 3))
        out = self._draws[:, :m]
        for j, r in enumerate(self.rngs):
            r[stream].standard_normal(out=out[j])
        return out

    def _scaled(self, stream: str, m: int, scale: np.ndarray, held: np.ndarray) -> np.ndarray:
        """normals x scale, exactly as runner.run scales them, seed-major (B, m, 3) in `held`."""
        if held.shape[1] < m or held.shape[0] != len(self.rngs):
            held = np.empty((len(self.rngs), m, 3))
        np.multiply(self._normals(stream, m), scale, out=held[:, :m])
        return held

    def _fill(self, start: int) -> None:
        m = min(CHUNK, self.n + 1 - start)  # the current has rows 0..n, the noises 0..n-1
        m_noise = max(0, min(m, self.n - start))
        self._meas = self._scaled("measurement", m_noise, self.r_scale, self._meas)
        if self.mode != "none":
            self._proc = self._scaled("process", m_noise, self.q_scale, self._proc)
        if self.has_current:
            draws = self._normals("current", m)
            cur = np.empty((len(self.rngs), m, 3))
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
        i = self._row(k)
        return self._proc[:, i]

    def current_body(self, k: int, J: np.ndarray) -> np.ndarray:
        """The current at t_k (k = 0..n) in the body frame, J^T c per seed, (B, 3)."""
        i = self._row(k)
        return (J.T @ self._cur[:, i].T).T


class ReferenceRows:
    """The reference at steps k and k + 1 as (B, 3) read-only views, shared by every seed
    (stride 0 along the seeds: no copies)."""

    def __init__(self, pos: np.ndarray, vel: np.ndarray, acc: np.ndarray, b: int) -> None:
        self.views = [np.broadcast_to(a[:, None, :], (len(a), b, 3)) for a in (pos, vel, acc)]

    def at(self, k: int) -> tuple[np.ndarray, ...]:
        """(eta_r, v_r, a_r) at k, then at k + 1."""
        p, v, a = self.views
        return p[k], v[k], a[k], p[k + 1], v[k + 1], a[k + 1]
