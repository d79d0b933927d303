"""B seeds' true world for the batched loop: the step core's state and buffers, compiled.

`BatchWorld` holds what `workbench.sim.step_core.advance` reads for B lanes (each seed's plant,
noise and current, its relative velocity, which lanes still run) and calls the compiled form of
that function (`batch_kernel`), the very code the per-seed runner interprets; positions, nu and
z are written straight into the batch's logs. `ReferenceRows` gives every seed the reference.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from workbench.sim.model import VehicleParams
from workbench.sim.seed_noise import SeedNoise
from workbench.sim.step_core import World, plant_rows, start


class BatchWorld:
    """The true world of B seeds: `vehicles[j]` is seed j's plant (seeds of one batch may have
    different plants: a sweep of added mass, drag or buoyancy), `rngs[j]` its streams."""

    def __init__(
        self,
        world: World,
        vehicles: Sequence[VehicleParams],
        rngs: list[dict[str, np.random.Generator]],
    ) -> None:
        b = len(vehicles)
        if len(rngs) != b:
            raise ValueError(f"{len(rngs)} seeds' streams for {b} vehicles")
        self.settings = world.settings(b)
        self.plant = tuple(np.array(row) for row in plant_rows(vehicles))
        self.noise = SeedNoise(world, rngs)
        self.vel = np.zeros(3 * b)  # velocity relative to the water, axis-major
        self.tnet, self.moved = np.empty(3 * b), np.empty(3 * b)
        self.live = np.ones(3 * b, dtype=bool)
        # numba is imported (and the compiled step loaded) only when a batch runs
        from workbench.sim.batch_kernel import advance_packed, advance_seeds, pack_settings

        self._advance = advance_seeds
        self._packed = advance_packed
        self._settings = pack_settings(self.settings)
        self._plant = np.stack(self.plant)

    def start(self, ref0: np.ndarray, pos0: np.ndarray, nu0: np.ndarray, z0: np.ndarray) -> None:
        """Position 0, nu(0) and z(0) into the logs' first rows (flat, axis-major)."""
        cur0, meas0 = self.noise.first()
        zeros, idle = np.zeros(len(self.vel)), np.zeros(len(self.vel), dtype=bool)
        start(self._advance, self.settings, self.plant, cur0, meas0, ref0, zeros, idle, self.vel,
              self.tnet, self.moved, pos0, nu0, z0)  # fmt: skip

    def advance(
        self,
        k: int,
        cmd: np.ndarray,
        ref_next: np.ndarray,
        pos: np.ndarray,
        pos_out: np.ndarray,
        nu_out: np.ndarray,
        z_out: np.ndarray,
    ) -> int:
        """Step k of every lane (step_core.advance); the number of running lanes that left the
        divergence bound, or -1 when a running lane's command is not finite (nothing moved:
        stop it, `hold`, and call again). All arrays flat (3B,) axis-major but ref_next (3,)."""
        proc, cur, meas, i = self.noise.blocks(k)
        return self._packed(
            self._settings, self._plant, cmd, proc, cur, meas, i, ref_next, self.live,
            pos, self.vel, self.tnet, self.moved, pos_out, nu_out, z_out,
        )  # fmt: skip

    def hold(self, active: np.ndarray) -> None:
        """Only the `active` lanes run on; the others are held at rest (never logged again)."""
        self.live[:] = np.tile(active, 3)


class ReferenceRows:
    """The reference at steps k and k + 1 as (B, 3) read-only views, shared by every seed
    (stride 0 along the seeds: no copies)."""

    def __init__(self, pos: np.ndarray, vel: np.ndarray, acc: np.ndarray, b: int) -> None:
        self.views = [np.broadcast_to(a[:, None, :], (len(a), b, 3)) for a in (pos, vel, acc)]

    def at(self, k: int) -> tuple[np.ndarray, ...]:
        """(eta_r, v_r, a_r) at k, then at k + 1."""
        p, v, a = self.views
        return p[k], v[k], a[k], p[k + 1], v[k + 1], a[k + 1]
