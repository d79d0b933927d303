"""Each seed's process noise, measurement noise and current, for the step core.

Drawn from the seed's own streams (`streams.streams`), so two controllers on one seed see the
same realisation bit for bit, and laid out as `workbench.sim.step_core.advance` reads them: per
step a row of 3B floats, axis-major. One seed's run draws everything at once; a batch draws
CHUNK steps at a time, so its memory stays bounded (a Generator gives the same numbers drawn
in chunks or all at once).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from workbench.sim.step_core import ZERO3, World, plant_rotation

CHUNK = 512  # control steps of noise a batch draws at once per seed


class SeedNoise:
    """Per-seed noise and current of a run (`rngs[j]`: seed j's streams), as the runner
    documents: standard normals per stream in step order, scaled by sqrt(Q) (times sqrt(T) in
    `velocity` mode) and sqrt(R) (0 when the scenario's measurement is the true velocity); the
    current is the constant plus a first-order Gauss-Markov
    process c(k+1) = exp(-T/tau) c(k) + sigma sqrt(1 - exp(-2T/tau)) w(k) (the exact
    discretisation of dc = -c/tau dt + sigma sqrt(2/tau) dW, stationary std sigma, from 0),
    turned into the body frame by J(psi_c)^T. A stream that is not used is not drawn.

    Held as a block of rows k = start .. start + m (row `start` kept from the block before);
    rows k >= n of the measurement and process noise are zero (z(n) is never used).
    """

    def __init__(
        self, world: World, rngs: list[dict[str, np.random.Generator]], chunk: int = CHUNK
    ):
        self.rngs, self.b, self.n, self.chunk = rngs, len(rngs), world.n_steps, max(1, chunk)
        self.mode = world.process_noise
        self.q_scale = np.sqrt(np.asarray(world.q, float)) * (
            math.sqrt(world.T) if self.mode == "velocity" else 1.0
        )
        # measurement = true (eq. 46 read literally): the sensor adds nothing, z = nu
        self.r_scale = np.sqrt(np.asarray(world.r, float)) * (world.measurement != "true")
        self.has_current = world.has_current
        self.base = np.asarray(world.current, float)
        self.gm_on = world.current_sigma > 0
        if self.gm_on:
            self.a = math.exp(-world.T / world.current_tau)
            self.sd = world.current_sigma * math.sqrt(1.0 - self.a * self.a)
        self.gm = np.zeros((self.b, 3))
        self.J = plant_rotation(world.psi_c)
        rows = min(self.chunk, self.n) + 1
        self.meas, self.proc, self.cur = (np.zeros((rows, 3 * self.b)) for _ in range(3))
        # seed-major scratch, reused block after block (a large one costs page faults)
        self._scratch = [np.empty((self.b, rows, 3)) for _ in range(2)]
        self.start, self.m = 0, 0
        self._fill(0)

    def _draw(self, stream: str, count: int, into: int) -> np.ndarray:
        """The next `count` standard normals x 3 of one stream, every seed: (B, count, 3)."""
        out = self._scratch[into][:, :count]
        for j, r in enumerate(self.rngs):
            r[stream].standard_normal(out=out[j])
        return out

    def _fill(self, start: int) -> None:
        """The block of rows start .. start + m."""
        if start:
            for block in (self.meas, self.proc, self.cur):
                block[0] = block[self.m]
        m = min(self.chunk, self.n - start)
        first = 0 if start == 0 else 1  # block row of the first new step
        count = m + 1 - first  # new rows: steps start + first .. start + m
        noisy = max(0, min(count, self.n - (start + first)))  # of them, steps < n
        for block, stream, scale, on in (
            (self.meas, "measurement", self.r_scale, True),
            (self.proc, "process", self.q_scale, self.mode != "none"),
        ):
            if on:
                draws = self._draw(stream, noisy, 0)
                self._put(block, first, np.multiply(draws, scale, out=draws), count)
        if self.has_current:
            draws, earth = self._draw("current", count, 0), self._scratch[1][:, :count]
            for i in range(count):
                earth[:, i] = self.base
                if self.gm_on:
                    earth[:, i] += self.gm
                    self.gm = self.a * self.gm + self.sd * draws[:, i]
            self._put(self.cur, first, np.matmul(earth, self.J, out=draws), count)  # J^T c
        self.start, self.m = start, m

    def _put(self, block: np.ndarray, first: int, values: np.ndarray, count: int) -> None:
        """values (B, rows, 3) into block rows first.. as (3B,) axis-major; zero after them."""
        rows = values.shape[1]
        view = block[first : first + count].reshape(count, 3, self.b)
        view[:rows] = values.transpose(1, 2, 0)
        view[rows:] = 0.0

    def at(self, k: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(process noise at k, current at k, current at k + 1, measurement noise at k + 1)."""
        if k >= self.start + self.m:
            self._fill(k)
        i = k - self.start
        return self.proc[i], self.cur[i], self.cur[i + 1], self.meas[i + 1]

    def blocks(self, k: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, int]:
        """(process noise, current, measurement noise blocks, row of step k in them): `at`'s
        rows are block[i], cur[i + 1] and meas[i + 1]."""
        if k >= self.start + self.m:
            self._fill(k)
        return self.proc, self.cur, self.meas, k - self.start

    def first(self) -> tuple[np.ndarray, np.ndarray]:
        """(current at 0, measurement noise at 0)."""
        return self.cur[0], self.meas[0]

    def lists(self) -> tuple[list[Any], list[Any], list[Any]]:
        """One seed's whole run (one block) as lists of 3 floats per step: process noise,
        current and measurement noise, rows 0 .. n."""
        if self.b != 1 or self.m != self.n:
            raise ValueError("lists() is for one seed's run held in one block")
        zero = [list(ZERO3)] * (self.n + 1)
        proc = self.proc.tolist() if self.mode != "none" else zero
        cur = self.cur.tolist() if self.has_current else zero
        return proc, cur, self.meas.tolist()
