"""`Trace`: everything one run produced, saved and loaded losslessly as `.npz`."""

from __future__ import annotations

import json
import os
import tempfile
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any

import numpy as np

_ARRAYS = ("t", "eta", "nu", "eta_r", "v_r", "tau", "z", "compute_ns", "eta_hat", "v_hat")


@dataclass
class Trace:
    """One run = scenario x controller x seed.

    Arrays: t (n+1,), eta / nu (n+1, 3) true earth position and body velocity at t_k,
    eta_r / v_r (n+1, 3) reference, tau (n, 3) command held over [t_k, t_k+1), z (n, 3) the
    measurement the controller saw, compute_ns (n,) time of controller.step, eta_hat / v_hat
    (n, 3) what the controller believed (NaN if it exposes no estimate).
    A run that stopped early (diverged or failed) has arrays cut at `n_done` steps.
    """

    t: np.ndarray
    eta: np.ndarray
    nu: np.ndarray
    eta_r: np.ndarray
    v_r: np.ndarray
    tau: np.ndarray
    z: np.ndarray
    compute_ns: np.ndarray
    eta_hat: np.ndarray
    v_hat: np.ndarray
    scenario: str = ""
    scenario_digest: str = ""
    controller: str = ""
    controller_options: dict[str, Any] = field(default_factory=dict)
    seed: int = 0
    T: float = 0.01
    steady_start: float = 20.0
    status: str = "ok"  # ok | diverged | failed
    reason: str = ""
    fail_step: int | None = None
    fail_time: float | None = None
    decision_period: int = 1
    used_oracle: bool = False
    tau_limit: float = float("inf")
    info: dict[str, float] = field(default_factory=dict)
    wall_s: float = 0.0

    @property
    def n_done(self) -> int:
        return len(self.tau)

    def meta(self) -> dict[str, Any]:
        return {f.name: getattr(self, f.name) for f in fields(self) if f.name not in _ARRAYS}

    def save(self, path: str | Path) -> None:
        """Write atomically (temp file + rename): an interruption leaves no half-written file."""
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        arrays = {name: getattr(self, name) for name in _ARRAYS}
        meta = json.dumps(self.meta(), default=_json_default)
        fd, tmp = tempfile.mkstemp(dir=path.parent, suffix=".tmp.npz")
        os.close(fd)
        try:
            np.savez(tmp, meta=np.array(meta), **arrays)
            os.replace(tmp, path)
        finally:
            if os.path.exists(tmp):
                os.unlink(tmp)

    @classmethod
    def load(cls, path: str | Path) -> Trace:
        with np.load(path, allow_pickle=False) as data:
            arrays = {name: data[name] for name in _ARRAYS}
            meta = json.loads(str(data["meta"]))
        meta["tau_limit"] = float(meta["tau_limit"])
        return cls(**arrays, **meta)


def _json_default(obj: Any) -> Any:
    if isinstance(obj, np.generic):
        return obj.item()
    raise TypeError(f"not JSON serialisable: {type(obj).__name__}")
