"""`Trace`: everything one run produced, saved and loaded losslessly as `.npz`."""

from __future__ import annotations

import json
import os
import tempfile
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any

import numpy as np

from workbench.sim.filemode import new_file_mode

_ARRAYS = ("t", "eta", "nu", "eta_r", "v_r", "tau", "z", "compute_ns", "eta_hat", "v_hat")


@dataclass
class Trace:
    """One run = scenario x controller x seed.

    Arrays: t (n+1,), eta / nu (n+1, 3) true earth position and body velocity at t_k,
    eta_r / v_r (n+1, 3) reference, tau (n, 3) command held over [t_k, t_k+1), z (n, 3) the
    measurement the controller saw, compute_ns (n,) time of controller.step (empty if
    batched), eta_hat / v_hat (n, 3) what the controller believed (NaN if it exposes no
    estimate).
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
    used_nominal_model: bool = False  # it was told the nominal vehicle model (ctx.nominal)
    tau_limit: float = float("inf")
    info: dict[str, float] = field(default_factory=dict)
    wall_s: float = 0.0
    # stepped with other seeds in one batch: compute_ns is empty and wall_s NaN, because a batch
    # step is not one controller step (per-seed runs measure that)
    batched: bool = False
    traceback: str = ""  # the controller's formatted traceback when it raised (for --debug)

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
        os.fchmod(fd, new_file_mode())  # mkstemp makes 0600: a trace follows the umask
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
        meta.setdefault("traceback", "")
        return cls(**arrays, **meta)

    def metrics(self) -> dict[str, Any]:
        """What the run measured (RMS per axis, effort, compute time, `info_*` counters...):
        no name of the run among them (those are `metadata()`), so a caller's own columns
        beside them are never overwritten."""
        from workbench.sim.metrics import RUN_METADATA, run_metrics

        return {k: v for k, v in run_metrics(self).items() if k not in RUN_METADATA}

    def metadata(self) -> dict[str, Any]:
        """What the run was: scenario, controller, seed, status and reason, what it was told."""
        from workbench.sim.metrics import RUN_METADATA

        return {key: getattr(self, key) for key in RUN_METADATA}

    def to_dataframe(self) -> Any:
        """One row per control instant t_k, k = 0..n (pandas, imported only here).

        Columns: t; true position x, y, z; reference x_ref..; error e_x.. (= ref - true);
        body velocity u, v, w; measurement meas_u..; command tau_x.. held over [t_k, t_k+1);
        estimates x_hat.., u_hat..; step_ns. Per-step columns are NaN on the last row (the
        run ends at t_n with no command after it)."""
        import pandas as pd

        n = len(self.t)
        columns: dict[str, np.ndarray] = {"t": self.t}
        for prefix, arr, names in _COLUMNS:
            data = getattr(self, arr)
            for i, axis in enumerate(names):
                columns[prefix.format(axis)] = _pad(data[:, i], n)
        columns["e_x"], columns["e_y"], columns["e_z"] = (self.eta_r - self.eta).T
        columns["step_ns"] = _pad(self.compute_ns.astype(float), n)
        return pd.DataFrame(columns)

    def to_csv(self, path: str | Path) -> None:
        """`to_dataframe` as CSV, written atomically (numbers only: use .npz to reload)."""
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=path.parent, suffix=".tmp.csv")
        os.fchmod(fd, new_file_mode())
        os.close(fd)
        try:
            self.to_dataframe().to_csv(tmp, index=False)
            os.replace(tmp, path)
        finally:
            if os.path.exists(tmp):
                os.unlink(tmp)


# (column pattern, array, axis names) in the order of `to_dataframe`
_COLUMNS = (
    ("{}", "eta", "xyz"),
    ("{}_ref", "eta_r", "xyz"),
    ("{}", "nu", "uvw"),
    ("v{}_ref", "v_r", "xyz"),
    ("meas_{}", "z", "uvw"),
    ("tau_{}", "tau", "xyz"),
    ("{}_hat", "eta_hat", "xyz"),
    ("{}_hat", "v_hat", "uvw"),
)


def _pad(values: np.ndarray, n: int) -> np.ndarray:
    """A per-step column (n - 1 values) padded with NaN to the n instants."""
    out = np.full(n, np.nan)
    out[: len(values)] = values
    return out


def _json_default(obj: Any) -> Any:
    if isinstance(obj, np.generic):
        return obj.item()
    raise TypeError(f"not JSON serialisable: {type(obj).__name__}")
