"""How the engine runs a set of cells: one settings object for every entry point.

`compare`, `study`, the Python API (`workbench.run_study`) and every later kind of study build
one `RunSettings` with `run_settings(...)`, the only place where a flag is checked, so a flag
means the same thing and has the same allowed range everywhere. Errors name the flag as the
caller spells it (`--jobs` on the command line, `jobs` from Python), the value and the range.

The output directory is resolved to an absolute path here, before any user code runs: a
controller that changes the working directory cannot split runs and report between two places.
"""

from __future__ import annotations

import math
import numbers
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from workbench.errors import UserError

# No run of the paper's experiments takes a minute; a run past this is stopped and failed.
DEFAULT_RUN_DEADLINE_S = 600.0
JOBS_MAX = 256
TIMING_REPS_MAX = 100
EXECUTORS = ("local", "dask")
# More runs to simulate than this start only when confirmed (`--yes`): see docs/studies.md.
CONFIRM_RUNS = 20_000


@dataclass(frozen=True)
class RunSettings:
    """Everything that says how (not what) to run: the cells come from the study.

    `seeds`: a count overriding the study's own seeds (None: the study's). `jobs`: worker
    processes (None: one per core). `run_deadline_s`: a run still going after this is stopped
    and recorded as failed (a batch of n seeds gets n times it). `step_budget_ms`: a controller
    step slower than this fails its run (None: no limit). `batch`: run the seeds of a cell whose
    controller has a batch version together (the same numbers). `timing_reps`: timed runs per
    cell in the serial timing pass, one per seed (None: no pass). `force`: replace an output
    directory that holds a different report. `yes`: start even with more than CONFIRM_RUNS runs
    to simulate."""

    out: Path
    seeds: int | None = None
    quick: bool = False
    jobs: int | None = None
    executor: str = "local"
    scheduler: str | None = None
    run_deadline_s: float = DEFAULT_RUN_DEADLINE_S
    step_budget_ms: float | None = None
    batch: bool = True
    timing_reps: int | None = 3
    resume: bool = False
    force: bool = False
    yes: bool = False  # start even above CONFIRM_RUNS runs to simulate

    @property
    def step_budget_s(self) -> float | None:
        return None if self.step_budget_ms is None else self.step_budget_ms / 1e3

    def as_manifest(self) -> dict[str, Any]:
        """The settings as the report's provenance shows them."""
        return {
            "out": str(self.out),
            "quick": self.quick,
            "jobs": self.jobs or "one per core",
            "executor": self.executor,
            "run_deadline_s": self.run_deadline_s,
            "step_budget_ms": self.step_budget_ms,
            "batch": self.batch,
            "timing": "serial timing pass" if self.timing_reps else "not measured (--no-timing)",
            "timing_reps": self.timing_reps,
            "resume": self.resume,
        }


def flag_name(key: str, cli: bool) -> str:
    """How the caller spells a setting: `--run-deadline-s` or `run_deadline_s`."""
    return "--" + key.replace("_", "-") if cli else key


def _is_int(value: Any) -> bool:
    return isinstance(value, numbers.Integral) and not isinstance(value, bool)


def _is_number(value: Any) -> bool:
    return isinstance(value, numbers.Real) and not isinstance(value, bool)


def check_int(name: str, value: Any, lo: int, hi: int) -> int:
    """An integer in [lo, hi] (numpy integers included), else a one-line UserError."""
    if not _is_int(value) or not lo <= int(value) <= hi:
        raise UserError(f"{name}={value!r}: allowed integers {lo}..{hi}")
    return int(value)


def check_positive(name: str, value: Any, hi: float, unit: str) -> float:
    """A finite number in (0, hi] (numpy floats included), else a one-line UserError."""
    if not _is_number(value) or not math.isfinite(float(value)) or not 0 < float(value) <= hi:
        raise UserError(f"{name}={value!r}: allowed a number of {unit} in (0, {hi:g}]")
    return float(value)


def check_out(name: str, value: Any) -> Path:
    """A report directory: a writable directory, or a path where one can be created; resolved
    to an absolute path now."""
    if not isinstance(value, (str, os.PathLike)) or not str(value).strip():
        raise UserError(f"{name}={value!r}: needs a directory path")
    text = str(value)
    path = Path(text).expanduser().resolve()
    if path.exists():
        if not path.is_dir():
            raise UserError(f"{name}={text!r}: exists and is not a directory")
        if not can_create_in(path):
            raise UserError(f"{name}={text!r}: directory is not writable")
        for sub in ("data", "figures", "tables"):
            inner = path / sub
            if inner.exists() and not (inner.is_dir() and can_create_in(inner)):
                raise UserError(f"{name}={text!r}: {sub}/ is not a writable directory")
        return path
    check_writable_parent(name, text, path)
    return path


def check_writable_parent(name: str, text: str, path: Path) -> None:
    """The nearest existing ancestor of `path` must be a directory we may create files in."""
    parent = path.parent
    while not parent.exists() and parent != parent.parent:
        parent = parent.parent
    if not parent.is_dir():
        raise UserError(f"{name}={text!r}: {str(parent)!r} is not a directory")
    if not can_create_in(parent):
        raise UserError(f"{name}={text!r}: directory {str(parent)!r} is not writable")


def can_create_in(directory: Path) -> bool:
    """Try it: permission bits say nothing for a privileged user or a read-only file system."""
    import tempfile

    try:
        fd, probe = tempfile.mkstemp(dir=directory, prefix=".write-check-", suffix=".tmp")
    except OSError:
        return False
    os.close(fd)
    os.unlink(probe)
    return True


def run_settings(
    *,
    out: Any,
    seeds: Any = None,
    seeds_max: int,
    quick: Any = False,
    jobs: Any = None,
    executor: Any = "local",
    scheduler: Any = None,
    run_deadline_s: Any = None,
    step_budget_ms: Any = None,
    batch: Any = True,
    timing_reps: Any = 3,
    resume: Any = False,
    force: Any = False,
    yes: Any = False,
    cli: bool = False,
) -> RunSettings:
    """Check every setting once (the one place) and build the settings object.

    `seeds_max` is the caller's study kind's limit on the seed count. A per-step budget above
    the run deadline could only fail every run and blame the controller: it is refused."""

    def name(key: str) -> str:
        return flag_name(key, cli)

    flags = {"quick": quick, "batch": batch, "resume": resume, "force": force, "yes": yes}
    for key, value in flags.items():
        if not isinstance(value, bool):
            raise UserError(f"{name(key)}={value!r}: allowed true or false")
    if isinstance(seeds, list | tuple | range):  # a count here; a list is the file's `seeds`
        raise UserError(
            f"{name('seeds')}={seeds!r}: allowed a count 1..{seeds_max} (seeds 0..n-1); give a "
            "list of seeds as the study's `seeds` key"
        )
    if seeds is not None:
        seeds = check_int(name("seeds"), seeds, 1, seeds_max)
    if jobs is not None:
        jobs = check_int(name("jobs"), jobs, 1, JOBS_MAX)
    if executor not in EXECUTORS:
        raise UserError(f"{name('executor')}={executor!r}: allowed {', '.join(EXECUTORS)}")
    if executor == "dask" and not scheduler:
        raise UserError(
            f"{name('executor')}=dask: needs {name('scheduler')} ADDRESS "
            "(e.g. tcp://127.0.0.1:8786)"
        )
    if scheduler is not None and not isinstance(scheduler, str):
        raise UserError(
            f"{name('scheduler')}={scheduler!r}: expected an address such as tcp://HOST:PORT"
        )
    deadline = DEFAULT_RUN_DEADLINE_S if run_deadline_s is None else run_deadline_s
    deadline = check_positive(name("run_deadline_s"), deadline, 86400.0 * 7, "seconds")
    if step_budget_ms is not None:
        step_budget_ms = check_positive(
            name("step_budget_ms"), step_budget_ms, deadline * 1e3, "ms (at most the run deadline)"
        )
    if timing_reps is not None:
        timing_reps = check_int(name("timing_reps"), timing_reps, 1, TIMING_REPS_MAX)
    return RunSettings(
        out=check_out(name("out"), out),
        seeds=seeds,
        quick=quick,
        jobs=jobs,
        executor=executor,
        scheduler=scheduler,
        run_deadline_s=deadline,
        step_budget_ms=step_budget_ms,
        batch=batch,
        timing_reps=timing_reps,
        resume=resume,
        force=force,
        yes=yes,
    )
