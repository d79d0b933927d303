"""The per-seed runner's world step compiled (numba): `step_core.advance` for one lane.

Interpreted, one step of the true world (clip, RK4, current, sensor, bound) is a few hundred
boxed float operations; compiled it is the same operations (`batch_kernel.advance_seeds`, the
source the batched loop compiles: no fastmath, so the same rounding as the interpreted step)
behind one call. The step reads its noise and reference rows and writes the next position,
velocity and measurement into whole-run arrays by index, so the loop builds no list per step.
The runner uses it only where numba is loaded already (a compiled controller loaded it): its
import would cost a short run more than the step saves.
"""

from __future__ import annotations

import numba
import numpy as np

from workbench.sim.batch_kernel import STEP_CORE_DIGEST, advance_seeds, pack_settings
from workbench.sim.step_core import Settings

# the rows of `noise` (process noise, current, measurement noise) and `log` (eta, nu, z)
PROC, CUR, MEAS = 0, 3, 6
ETA, NU, Z = 0, 3, 6


def settings_array(s: Settings) -> np.ndarray:
    """`Settings` of one lane as the floats `world_step` takes (every field, flags as 0 / 1)."""
    if s.lanes != 1:
        raise ValueError("the serial world step is for one lane")
    return pack_settings(s)


def _world_step(step_core_digest: str):
    """`world_step`, closing over the step core's digest (see `batch_kernel._packed_step`:
    numba would not see an edited `step_core.advance` in a cached caller otherwise)."""

    @numba.njit(cache=True)
    def world_step(
        sf: np.ndarray,
        plant: np.ndarray,
        cmd: np.ndarray,
        noise: np.ndarray,
        ref: np.ndarray,
        k: int,
        buf: np.ndarray,
        log: np.ndarray,
    ) -> int:  # pragma: no cover - compiled; tested against the interpreted step (test_runner)
        """Step k -> k + 1 of one lane: `advance` with the command `cmd`, noise rows k and k + 1 of
        `noise` (n + 1, 9), the reference row k + 1 of `ref`, position row k of `log` (n + 1, 9);
        writes row k + 1 of `log`; `buf` (3, 3) is the relative velocity and advance's scratch."""
        step_core_digest  # noqa: B018 - in the closure, so in the cache's key
        now, nxt = noise[k], noise[k + 1]
        out = log[k + 1]
        return advance_seeds(
            sf, (plant[0], plant[1], plant[2], plant[3]), cmd, now[PROC : PROC + 3],
            now[CUR : CUR + 3], nxt[CUR : CUR + 3], nxt[MEAS : MEAS + 3], ref[k + 1],
            (True, True, True), log[k, ETA : ETA + 3], buf[0], buf[1], buf[2], out[ETA : ETA + 3],
            out[NU : NU + 3], out[Z : Z + 3],
        )  # fmt: skip

    return world_step


world_step = _world_step(STEP_CORE_DIGEST)


def load() -> None:
    """Load (or compile) the step on arrays of the types the runner passes."""
    one = np.ones(len(Settings._fields))  # one lane, one substep; every field of Settings
    ref = np.zeros((2, 3))
    ref.setflags(write=False)  # the runner's reference is read-only
    cmd = np.zeros(3)
    world_step(one, np.ones((4, 3)), cmd, np.zeros((2, 9)), ref, 0,
               np.zeros((3, 3)), np.zeros((2, 9)))  # fmt: skip
