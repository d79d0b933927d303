"""The Python API (`import workbench`): thin wrappers over the simulation for a notebook.

The same code paths as the command line, so a number from `workbench.run(...)` equals the one
`python -m workbench run --json` prints for the same scenario, controller, options and seed.
Option values have the field's type here (no text conversion: that is only for the CLI).
"""

from __future__ import annotations

import numbers
import os
from collections.abc import Callable, Iterable
from pathlib import Path
from typing import TYPE_CHECKING, Any

from workbench.errors import UserError
from workbench.sim.scenario import Scenario, builtin_scenario, with_overrides
from workbench.sim.scenario import load_scenario as _load_file
from workbench.sim.trace import Trace

if TYPE_CHECKING:  # pandas is imported where a frame is built: `import workbench` stays light
    import pandas as pd

SEED_LIMIT = 2**63  # numpy's SeedSequence takes any integer >= 0; a run id stores it in 64 bits


def load_scenario(name_or_path: str | Path | Scenario, **overrides: Any) -> Scenario:
    """A built-in scenario by name, or a TOML file, with fields overridden.

    Overrides take the same names and types as the TOML file (`duration=20.0`,
    `kp=(19, 8, 3)`, `noise={"case": 2}`, `reference={"kind": "helix", "radius": 3.0}`) and are
    validated the same way: a bad one raises `ScenarioError` naming the field and the range.
    The scenario is named for what changed (`paper-case1+duration=20`) unless `name=` is
    given, so tables and traces never call a changed scenario by its base's name."""
    if isinstance(name_or_path, Scenario):
        base = name_or_path
    else:
        text = str(name_or_path)
        is_file = text.endswith(".toml") or Path(text).exists()
        base = _load_file(text) if is_file else builtin_scenario(text)
    if not overrides:
        return base
    if "name" not in overrides:
        overrides = {**overrides, "name": changed_name(base.name, overrides)}
    return with_overrides(base, overrides)


def changed_name(base: str, overrides: dict[str, Any]) -> str:
    """`base+key=value,...` in key order; a table's keys as `table.key`."""
    parts = []
    for key in sorted(overrides):
        value = overrides[key]
        if isinstance(value, dict):
            parts += [f"{key}.{k}={_short(v)}" for k, v in sorted(value.items())]
        else:
            parts.append(f"{key}={_short(value)}")
    return f"{base}+{','.join(parts)}"


def _short(value: Any) -> str:
    if isinstance(value, list | tuple):
        return "(" + ",".join(_short(v) for v in value) + ")"
    if isinstance(value, float):
        return f"{value:g}"
    return str(value)


def check_seed(value: Any, name: str = "seed") -> int:
    """An integer 0 <= seed < 2**63 (numpy integers included), else a one-line UserError."""
    ok = isinstance(value, numbers.Integral) and not isinstance(value, bool)
    if not ok or not 0 <= int(value) < SEED_LIMIT:
        raise UserError(f"{name}={value!r}: allowed integers 0 <= seed < 2**63")
    return int(value)


def check_seeds(seeds: Any) -> list[int]:
    """A sequence of distinct seeds, each checked by `check_seed`."""
    if isinstance(seeds, str | bytes) or not isinstance(seeds, Iterable):
        raise UserError(f"seeds={seeds!r}: expected a sequence of integers, e.g. range(20)")
    out = [check_seed(s, f"seeds[{i}]") for i, s in enumerate(seeds)]
    if not out:
        raise UserError("seeds=[]: give at least one seed")
    twice = sorted({s for s in out if out.count(s) > 1})
    if twice:
        raise UserError(f"seeds: seed {twice[0]} is given twice")
    return out


def make_controller(name_or_path: str, **options: Any) -> Any:
    """A fresh controller: a registered name (`tdc`, `enkf_tde`, a plug-in) or `file.py:Class`.

    Options are checked against what the controller declares (`ControllerError` otherwise)."""
    from workbench.sim.registry import ControllerSpec, controller_entries, entry_name
    from workbench.sim.registry import make_controller as _make

    if not isinstance(name_or_path, str | os.PathLike):
        raise UserError(
            f"controller={name_or_path!r}: expected a registered name (see `python -m "
            "workbench list`) or path/to/file.py:ClassName"
        )
    name_or_path = os.fspath(name_or_path)
    entries = controller_entries([name_or_path])
    return _make(ControllerSpec(entry_name(name_or_path, entries), dict(options)), entries)


def run(
    scenario: str | Path | Scenario,
    controller: Any,
    *,
    seed: int | None = None,
    step_budget_s: float | None = None,
) -> Trace:
    """One closed-loop run -> `Trace` (`.metrics()`, `.to_dataframe()`, `.save(path)`).

    `scenario` is a Scenario or what `load_scenario` takes; `controller` an instance or what
    `make_controller` takes (then built with its defaults). `seed` defaults to the scenario's.
    `step_budget_s`: a step slower than this fails the run (a number in (0, 600] s).
    A controller that raises does not raise here: the trace says `status == "failed"`."""
    from workbench.sim.runner import run as _run

    if seed is not None:
        seed = check_seed(seed)
    if step_budget_s is not None:  # a finite time > 0, at most the default run deadline
        from workbench.study.settings import DEFAULT_RUN_DEADLINE_S, check_positive

        step_budget_s = check_positive("step_budget_s", step_budget_s, DEFAULT_RUN_DEADLINE_S, "s")
    if not isinstance(scenario, Scenario):
        scenario = load_scenario(scenario)
    if isinstance(controller, str | os.PathLike):
        controller = make_controller(controller)
    elif not callable(getattr(controller, "step", None)):
        raise UserError(
            f"controller={controller!r}: expected a controller (with reset and step), a "
            "registered name or path/to/file.py:ClassName"
        )
    return _run(scenario, controller, seed=seed, step_budget_s=step_budget_s)


def run_seeds(
    scenario: str | Path | Scenario,
    controller: str | Callable[[], Any],
    seeds: Iterable[int] = range(20),
    *,
    jobs: int = 1,
    batch: bool = True,
    **options: Any,
) -> pd.DataFrame:
    """One controller on one scenario over many seeds -> a DataFrame, one row per seed.

    Each row is `{**trace.metadata(), **trace.metrics()}` of `run(scenario, controller,
    seed=s)`, with the scenario's name; the seeds are stepped together as one batch where the
    law has a batch version (`batch=False`: one run per seed; the numbers are the same).
    `controller` is a registered name or `file.py:Class` built with `options`, or a function
    of no argument that returns a fresh controller. `jobs` > 1 splits the seeds over that many
    worker processes (call it under `if __name__ == "__main__":` in a script). Every value is
    hashable (tuples, and `*_x`/`*_y`/`*_z` columns for vectors), so the frame groups by any
    column."""
    import pandas as pd

    seed_list = check_seeds(seeds)
    if isinstance(jobs, bool) or not isinstance(jobs, numbers.Integral) or not 1 <= jobs <= 256:
        raise UserError(f"jobs={jobs!r}: allowed integers 1..256")
    if not isinstance(scenario, Scenario):
        scenario = load_scenario(scenario)
    if isinstance(controller, str):
        make_controller(controller, **options)  # a bad name or option: one line, before a run
    elif options:
        raise UserError("run_seeds: options are for a controller given by name; got a factory")
    elif not callable(controller):
        raise UserError(
            f"controller={controller!r}: expected a name, file.py:Class, or a function that "
            "returns a fresh controller (every seed needs its own)"
        )
    chunks = [seed_list[i::jobs] for i in range(min(jobs, len(seed_list)))]
    if len(chunks) == 1:
        rows = _seed_rows(scenario, controller, options, seed_list, batch)
    else:
        rows = _in_workers(scenario, controller, options, chunks, batch)
    by_seed = {row["seed"]: row for row in rows}
    return pd.DataFrame([by_seed[s] for s in seed_list])


def _seed_rows(
    scenario: Scenario,
    controller: str | Callable[[], Any],
    options: dict[str, Any],
    seeds: list[int],
    batch: bool,
) -> list[dict[str, Any]]:
    """The metrics rows of `seeds`, batched where the controller allows it."""
    from workbench.sim.batch import run_batch
    from workbench.sim.frame_rows import hashable_row
    from workbench.sim.runner import run as _run

    if isinstance(controller, str):
        name = controller

        def factory() -> Any:
            return make_controller(name, **options)

    else:
        factory = controller
    if batch:
        traces = run_batch(scenario, factory, seeds)
    else:
        traces = [_run(scenario, factory(), seed=s) for s in seeds]
    return [hashable_row({**tr.metadata(), **tr.metrics()}) for tr in traces]


def _in_workers(
    scenario: Scenario,
    controller: str | Callable[[], Any],
    options: dict[str, Any],
    chunks: list[list[int]],
    batch: bool,
) -> list[dict[str, Any]]:
    import multiprocessing
    import pickle
    from concurrent.futures import ProcessPoolExecutor

    try:
        pickle.dumps(controller)
    except Exception:  # noqa: BLE001 - a lambda or a local function cannot go to a worker
        raise UserError(
            "run_seeds(jobs > 1): the controller factory cannot be sent to a worker process "
            "(a lambda or a local function); give a name, file.py:Class or a module-level class"
        ) from None
    from workbench.sim.isolation import check_main_guard

    check_main_guard("run_seeds(jobs > 1)")
    ctx = multiprocessing.get_context("spawn")
    with ProcessPoolExecutor(len(chunks), mp_context=ctx) as pool:
        futures = [
            pool.submit(_seed_rows, scenario, controller, options, chunk, batch) for chunk in chunks
        ]
        return [row for future in futures for row in future.result()]


def plot_trace(trace: Trace, path: str | Path | None = None) -> Any:
    """The figure `python -m workbench plot` draws for a trace (3D path, tracking, error,
    command): the matplotlib Figure, or with `path` (.svg or .png) the file written.

    A function of the API rather than a `Trace` method: the trace lives in the simulation
    layer, which never imports the report layer that draws figures."""
    from workbench.report.trace_plot import save_trace_figure, trace_figure

    return trace_figure(trace) if path is None else save_trace_figure(trace, path)
