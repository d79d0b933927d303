"""The step core compiled (numba) for B seeds: `workbench.sim.step_core.advance`, unchanged.

With numpy, one step of B seeds is some forty array operations, each paying numpy's call cost:
for a 20-seed cell that cost, not the arithmetic, was half the batched loop. Compiled, the step
is the scalar arithmetic of `step_core` itself -- the source the per-seed runner interprets --
so every seed's numbers are its per-seed run's, bit for bit. numba does not contract a multiply
and an add into one fused operation unless told to (no fastmath here), so the rounding is the
interpreted one. This module is imported only when a batch runs, so numba's import and the
compile (once, then cached on disk) stay off `run` and the CLI.

`advance_packed` is the same step called with its settings as one float array and the plant as
one (4, 3B) array: numba types a named tuple and a tuple of arrays argument by argument on
every call, which cost more than the step itself for a small batch; flat arrays it types at
once. `advance` unpacks the settings array as it unpacks the tuple (every field of `Settings`,
so a field added there needs no edit here); the plant's tuple is rebuilt from the same rows.
It also takes the noise as the blocks `seed_noise.SeedNoise` holds and the step's row in them,
and refuses a step (returns -1, nothing moved) when a running lane's command is not finite,
so the loop stops that lane first without a check of its own every step.
"""

from __future__ import annotations

import hashlib
import inspect
import math

import numba
import numpy as np

from workbench.sim import step_core

advance_seeds = numba.njit(cache=True)(step_core.advance)
# the step core's source: what a cached function that calls `advance_seeds` closes over
STEP_CORE_DIGEST = hashlib.sha256(inspect.getsource(step_core).encode()).hexdigest()


def pack_settings(s: step_core.Settings) -> np.ndarray:
    """The settings as `advance_packed` takes them (every field a float64, exactly)."""
    return np.array([float(v) for v in s])


def _packed_step(step_core_digest: str):
    """`advance_packed`, closing over `step_core_digest`: numba keys a cached function's
    entry on its own file and its closure, not on the functions it calls, so without the
    digest an edited `step_core.advance` would still run its old compiled self here."""

    @numba.njit(cache=True)
    def advance_packed(
        settings, plant, cmd, proc, cur, meas, i, ref_next, live, pos, vel, tnet, moved, pos_out,
        nu_out, z_out,
    ):  # fmt: skip  # pragma: no cover - compiled; tested through the batched runs
        """`advance` with `pack_settings(s)`, the plant rows stacked (4, 3B) and the noise blocks
        (proc, cur, meas) with the step's row i in them; -1 when a live lane's command is not
        finite (nothing stepped), else `advance`'s count."""
        step_core_digest  # noqa: B018 - in the closure, so in the cache's key
        for a in range(cmd.shape[0]):
            if live[a] and not math.isfinite(cmd[a]):
                return -1
        rows = (plant[0], plant[1], plant[2], plant[3])
        return advance_seeds(settings, rows, cmd, proc[i], cur[i], cur[i + 1], meas[i + 1],
                             ref_next, live, pos, vel, tnet, moved, pos_out, nu_out,
                             z_out)  # fmt: skip

    return advance_packed


advance_packed = _packed_step(STEP_CORE_DIGEST)
