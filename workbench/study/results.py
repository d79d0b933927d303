"""Raw per-run results on disk: the resume cache, small traces for figures, the runs table.

Layout under the report directory (default `reports/`):
  data/runs/<run_id>.json     one metrics row per finished run (the `--resume` cache)
  data/traces/<run_id>.json   a small downsampled trace (every 0.1 s) of runs that figures use
  data/runs.csv               every row the report uses, in a fixed order
  data/manifest.json          experiments, cells, provenance, wall time (see workbench.cli.compare)
  data/timing.json            the serial timing pass: every compute time the report quotes
                              (workbench.study.timing; never cached across code or machines)

`run_id` hashes scenario digest + controller spec key + seed + code version, so a cached row is
reused only for exactly the same run of exactly the same simulation code. Every file is written
atomically (temporary file in the same directory + rename): an interrupted compare leaves either
the old file or the new one, never half of one. A temporary file's name carries its writer's pid
(`.<name>.<pid>.<random>.tmp`), so the next compare removes those whose writer is gone and
never one that a live process is still writing.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import re
import tempfile
import time
from collections.abc import Iterable
from importlib import metadata
from pathlib import Path
from typing import Any

import numpy as np

PACKAGE_ROOT = Path(__file__).resolve().parents[2]
TRACE_PERIOD = 0.1  # s between stored trace samples
PERCENTILES = tuple(range(0, 101))  # of per-step compute time, kept with each stored trace
TMP_SUFFIX = ".tmp"
_TMP_PID = re.compile(r"^\..+\.(\d+)\.[^.]+\.tmp$")
UNTAGGED_TMP_AGE_S = 3600.0  # a temporary file without a pid is stale after an hour


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # exists, owned by someone else
        return True
    return True


def is_stale_temporary(path: Path, now: float | None = None) -> bool:
    """A leftover of an interrupted atomic write: its writer's pid is gone (or, for a name
    without a pid, it is older than UNTAGGED_TMP_AGE_S)."""
    if not path.name.endswith(TMP_SUFFIX) or not path.is_file():
        return False
    m = _TMP_PID.match(path.name)
    if m is not None:
        return int(m.group(1)) != os.getpid() and not _alive(int(m.group(1)))
    try:
        age = (time.time() if now is None else now) - path.stat().st_mtime
    except OSError:
        return False
    return age > UNTAGGED_TMP_AGE_S


def atomic_write_text(path: Path, text: str) -> None:
    """Write text via a temporary file + rename (readers never see a partial file)."""
    atomic_write_bytes(path, text.encode("utf-8"))


def atomic_write_bytes(path: Path, data: bytes) -> None:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(
        dir=path.parent, prefix=f".{path.name}.{os.getpid()}.", suffix=TMP_SUFFIX
    )
    try:
        os.fchmod(fd, 0o644)  # mkstemp makes 0600; a report is meant to be read by others
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)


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


def _clean(value: Any) -> Any:
    """JSON-safe scalars (NaN/inf as None, numpy scalars as Python)."""
    if isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


class ResultStore:
    """The data/ directory of one report: cached rows and traces by run id."""

    def __init__(self, out_dir: str | Path) -> None:
        self.out = Path(out_dir)
        self.data = self.out / "data"
        self.runs_dir = self.data / "runs"
        self.traces_dir = self.data / "traces"

    def remove_stale_temporaries(self) -> int:
        """Delete leftovers of interrupted writes in the report directory; returns how many."""
        removed = 0
        dirs = [self.out, self.data, self.runs_dir, self.traces_dir]
        dirs += [self.out / "figures", self.out / "tables"]
        for directory in dirs:
            if not directory.is_dir():
                continue
            for path in directory.glob(f"*{TMP_SUFFIX}"):
                if is_stale_temporary(path):
                    path.unlink(missing_ok=True)
                    removed += 1
        return removed

    # --- the resume cache ---
    def load_row(self, rid: str) -> dict[str, Any] | None:
        path = self.runs_dir / f"{rid}.json"
        try:
            row = json.loads(path.read_text())
        except (OSError, ValueError):
            return None
        return row if isinstance(row, dict) and row.get("run_id") == rid else None

    def save_row(self, row: dict[str, Any]) -> None:
        clean = {k: _clean(v) for k, v in row.items()}
        atomic_write_text(self.runs_dir / f"{row['run_id']}.json", json.dumps(clean, indent=1))

    def has_trace(self, rid: str) -> bool:
        return (self.traces_dir / f"{rid}.json").is_file()

    def save_trace(self, rid: str, trace: dict[str, Any]) -> None:
        atomic_write_text(self.traces_dir / f"{rid}.json", json.dumps(trace, separators=(",", ":")))

    def load_trace(self, rid: str) -> dict[str, np.ndarray] | None:
        try:
            raw = json.loads((self.traces_dir / f"{rid}.json").read_text())
        except (OSError, ValueError):
            return None
        return {k: (np.asarray(v, float) if isinstance(v, list) else v) for k, v in raw.items()}

    def prune(self, version: str) -> int:
        """Drop cached rows of other code versions (never reusable) and traces without a row.
        Rows of the current version stay, even of experiments this compare did not run."""
        alive: set[str] = set()
        dropped = 0
        for path in self.runs_dir.glob("*.json") if self.runs_dir.is_dir() else []:
            try:
                current = json.loads(path.read_text()).get("code_version") == version
            except (OSError, ValueError, AttributeError):
                current = False
            if current:
                alive.add(path.stem)
            else:
                path.unlink(missing_ok=True)
                dropped += 1
        for path in self.traces_dir.glob("*.json") if self.traces_dir.is_dir() else []:
            if path.stem not in alive:
                path.unlink(missing_ok=True)
        return dropped

    # --- the report's inputs ---
    def write_runs_table(self, rows: list[dict[str, Any]]) -> None:
        import pandas as pd  # here, not at the top: `run` and `list` start without pandas

        frame = pd.DataFrame(rows)
        if not frame.empty:
            frame = frame.sort_values(["scenario_digest", "spec_key", "seed"], kind="stable")
        atomic_write_text(self.data / "runs.csv", frame.to_csv(index=False))

    def read_runs_table(self) -> Any:
        import pandas as pd

        return pd.read_csv(self.data / "runs.csv", keep_default_na=True)

    def write_manifest(self, manifest: dict[str, Any]) -> None:
        atomic_write_text(
            self.data / "manifest.json", json.dumps(manifest, indent=1, default=_json_default)
        )

    def read_manifest(self) -> dict[str, Any]:
        return json.loads((self.data / "manifest.json").read_text())

    # --- the timing pass (workbench.study.timing) ---
    def write_timing(self, doc: dict[str, Any]) -> None:
        clean = {"meta": doc["meta"], "rows": [_clean_row(r) for r in doc["rows"]]}
        atomic_write_text(self.data / "timing.json", json.dumps(clean, indent=1))

    def read_timing(self) -> dict[str, Any] | None:
        """The timing document, or None when absent or unreadable."""
        try:
            doc = json.loads((self.data / "timing.json").read_text())
        except (OSError, ValueError):
            return None
        return doc if isinstance(doc, dict) and isinstance(doc.get("rows"), list) else None

    def remove_timing(self) -> None:
        """A compare without the timing pass must not show an older pass's times."""
        (self.data / "timing.json").unlink(missing_ok=True)


def _clean_row(row: dict[str, Any]) -> dict[str, Any]:
    return {k: [_clean(x) for x in v] if isinstance(v, list) else _clean(v) for k, v in row.items()}


def _json_default(obj: Any) -> Any:
    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    return str(obj)


def downsample_trace(trace: Any, period: float = TRACE_PERIOD) -> dict[str, Any]:
    """What figures need from a Trace, every `period` s: time, true, reference and believed
    position, the command, and percentiles of the per-step compute time (decision steps)."""
    from workbench.sim.metrics import decision_compute_ns

    stride = max(1, int(round(period / trace.T)))
    idx = np.arange(0, len(trace.t), stride)
    n_est = len(trace.eta_hat)
    est_idx = idx[idx < n_est]

    def rounded(a: np.ndarray) -> list:
        return np.round(np.asarray(a, float), 4).tolist()  # 0.1 mm, 0.1 mN: plenty

    ns = decision_compute_ns(trace)
    pct = np.percentile(ns / 1e3, PERCENTILES).tolist() if len(ns) else []
    return {
        "t": rounded(trace.t[idx]),
        "eta": rounded(trace.eta[idx]),
        "eta_r": rounded(trace.eta_r[idx]),
        "eta_hat": rounded(trace.eta_hat[est_idx]),
        "tau": rounded(trace.tau[est_idx]),
        "step_us_percentiles": [round(v, 3) for v in pct],
        "status": trace.status,
        "fail_time": trace.fail_time,
    }
