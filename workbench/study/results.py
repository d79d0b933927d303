"""Results of runs: run identity (code version, run id), the small trace kept for figures, and
the results database of an output directory (`ResultStore`, workbench.study.store).

Layout under the report directory (default `reports/`):
  data/results.sqlite   every finished run (the `--resume` cache), the traces figures use, the
                        manifest (experiments, cells, settings, provenance) and the serial
                        timing pass (workbench.study.timing; never reused across code or machines)
  data/runs.csv         the report's runs, exported from the database (and data/runs.parquet
                        where pyarrow is installed)

`run_id` hashes scenario digest + controller spec key + seed + code version, so a cached row is
reused only for exactly the same run of exactly the same simulation code. Other files (the
HTML, tables, figures) are written atomically: an interrupted write leaves the old file or the
new one, never half of one.
"""

from __future__ import annotations

import hashlib
import json
from collections.abc import Iterable, Sequence
from importlib import metadata
from pathlib import Path
from typing import Any

import numpy as np

from workbench.study.store import ResultStore, SchemaError, StoreError
from workbench.study.store.files import (
    TMP_SUFFIX,
    atomic_write_bytes,
    atomic_write_text,
    is_stale_temporary,
)

PACKAGE_ROOT = Path(__file__).resolve().parents[2]
TRACE_PERIOD = 0.1  # s between stored trace samples
PERCENTILES = tuple(range(0, 101))  # of per-step compute time, kept with each stored trace

__all__ = [
    "TMP_SUFFIX",
    "ResultStore",
    "SchemaError",
    "StoreError",
    "atomic_write_bytes",
    "atomic_write_text",
    "code_version",
    "downsample_trace",
    "downsample_traces",
    "is_stale_temporary",
    "run_id",
]

# Everything that can change a result row: the laws, the simulation, and the study layer (which
# builds the rows). Whole packages, found on disk, so a new module is covered without a list.
RESULT_PACKAGES = ("controllers", "workbench/sim", "workbench/study")
# Distributions whose numbers enter a row: random streams (numpy), solvers and their front ends.
RESULT_DISTRIBUTIONS = (
    "numpy",
    "numba",
    "scipy",
    "casadi",
    "osqp",
    "qpsolvers",
    "cvxpy",
    "daqp",
    "quadprog",
    "proxsuite",
    "piqp",
    "clarabel",
    "filterpy",
)


def result_sources(root: Path = PACKAGE_ROOT) -> list[Path]:
    """Every Python file of the result packages under `root`, in a fixed order."""
    files: list[Path] = []
    for package in RESULT_PACKAGES:
        files += sorted((root / package).rglob("*.py"))
    return files


def _distribution_version(name: str) -> str:
    try:
        return metadata.version(name)
    except metadata.PackageNotFoundError:
        return "absent"


def code_version(extra_files: Iterable[str | Path] = (), root: Path = PACKAGE_ROOT) -> str:
    """Hash of the source of every module that can change a result row, the versions of the
    numerical distributions, and any controller files loaded by path."""
    versions = ", ".join(f"{d} {_distribution_version(d)}" for d in RESULT_DISTRIBUTIONS)
    h = hashlib.sha256(versions.encode())
    for path in result_sources(root):
        h.update(path.relative_to(root).as_posix().encode())
        h.update(path.read_bytes())
    for path in (Path(p) for p in extra_files):
        h.update(path.name.encode())
        h.update(path.read_bytes())
    return h.hexdigest()[:16]


def run_id(scenario_digest: str, spec_key: str, seed: int, version: str) -> str:
    blob = json.dumps([scenario_digest, spec_key, int(seed), version]).encode()
    return hashlib.sha256(blob).hexdigest()[:20]


def downsample_trace(trace: Any, period: float = TRACE_PERIOD) -> dict[str, Any]:
    """What figures and metrics of traces need from a Trace, every `period` s: time, true,
    reference and believed position, body velocity, the command, and percentiles of the
    per-step compute time (decision steps)."""
    stride = max(1, int(round(period / trace.T)))
    idx = np.arange(0, len(trace.t), stride)
    n_est = len(trace.eta_hat)
    est_idx = idx[idx < n_est]

    def rounded(a: np.ndarray) -> np.ndarray:
        return np.round(np.asarray(a, float), 4)  # 0.1 mm, 0.1 mN: plenty

    arrays = {
        "t": rounded(trace.t[idx]),
        "eta": rounded(trace.eta[idx]),
        "eta_r": rounded(trace.eta_r[idx]),
        "nu": rounded(trace.nu[idx]),
        "eta_hat": rounded(trace.eta_hat[est_idx]),
        "tau": rounded(trace.tau[est_idx]),
    }
    return _small(trace, arrays)


def _small(trace: Any, arrays: dict[str, np.ndarray]) -> dict[str, Any]:
    from workbench.sim.metrics import decision_compute_ns

    ns = decision_compute_ns(trace)
    pct = np.percentile(ns / 1e3, PERCENTILES).tolist() if len(ns) else []
    return {
        **arrays,
        "step_us_percentiles": [round(v, 3) for v in pct],
        "status": trace.status,
        "fail_time": trace.fail_time,
    }


_SAMPLED = ("t", "eta", "eta_r", "nu")  # at every stored sample
_ESTIMATED = ("eta_hat", "tau")  # at the stored samples the controller estimated


def downsample_traces(traces: Sequence[Any], period: float = TRACE_PERIOD) -> list[dict[str, Any]]:
    """`downsample_trace` of each trace, value for value: traces of one shape (the seeds of a
    batch) are sampled and rounded together, one numpy pass per array for the group instead
    of six small ones per trace (the rounding is elementwise, so each value is the same)."""
    out: list[dict[str, Any] | None] = [None] * len(traces)
    groups: dict[tuple, list[int]] = {}
    for i, tr in enumerate(traces):
        key = (tr.T, *(np.shape(getattr(tr, n)) for n in (*_SAMPLED, *_ESTIMATED)))
        groups.setdefault(key, []).append(i)
    for members in groups.values():
        first = traces[members[0]]
        if len(members) == 1:
            out[members[0]] = downsample_trace(first, period)
            continue
        stride = max(1, int(round(period / first.T)))
        idx = np.arange(0, len(first.t), stride)
        est_idx = idx[idx < len(first.eta_hat)]

        def stacked(name: str, at: np.ndarray, members: list[int] = members) -> np.ndarray:
            picked = [np.asarray(getattr(traces[i], name)[at], float) for i in members]
            return np.round(np.stack(picked), 4)

        arrays = {n: stacked(n, idx) for n in _SAMPLED}
        arrays.update({n: stacked(n, est_idx) for n in _ESTIMATED})
        for k, i in enumerate(members):
            out[i] = _small(traces[i], {n: a[k] for n, a in arrays.items()})
    return out  # type: ignore[return-value]
