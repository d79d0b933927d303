"""A researcher's study file (TOML): parse, validate, and expand its sweeps into cells.

Read with tomllib: nothing in the file is executed except the controller files it names
(`path.py:Class`, relative to the study file). Every error is one `StudyError` line naming the
file, the key, the value and what is allowed; the scenario and controller validators are reused
(each sweep value builds its scenario or controller at load time), never duplicated here.

    title = "Helix under a current"        # required
    description = "..."                     # optional
    seeds = 20                              # a count (seeds 0..n-1) or a list of seeds
    baseline = "TDC"                        # a controller label (default: the first controller)
    metrics = ["rms_whole", "rms_steady"]   # see METRICS
    steady_start = 20.0                     # optional: every scenario's steady window, s
    tau_max = 300.0                         # optional: one thrust limit (N) for plant and laws
    [[scenario]]
    label = "helix"
    base = "paper-case1"                    # or name = "<built-in>" / "path.toml" (alone)
    current = [0.2, 0.0, 0.0]               # any scenario field ...
    [scenario.reference]                    # ... and sub-table: vehicle, noise, reference
    kind = "helix"
    [[controller]]
    label = "TDC"
    name = "tdc"                            # registry name or path/to/file.py:Class
    options = { estimator = "enkf" }
    estimator_options = { n_ensemble = 50 } # the estimator's own options (checked by it)
    [[sweep]]
    field = "T"                             # scenario field, noise.r, reference.radius, ...
    values = [0.01, 0.02, 0.05]             # or controller.<label>.<option>, or
                                            # controller.<label>.estimator_options.<key>
"""

from __future__ import annotations

import dataclasses
import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from controllers.base import ControllerError
from workbench.errors import ScenarioError, UserError
from workbench.sim.context import control_context
from workbench.sim.controller_options import options_schema
from workbench.sim.registry import (
    ControllerSpec,
    builtin_entries,
    controller_entries,
    make_controller,
    option_error,
)
from workbench.sim.scenario import (
    Scenario,
    builtin_scenario,
    builtin_scenarios,
    scenario_from_dict,
)
from workbench.study.base import Study
from workbench.study.experiments import Cell, Experiment, shortened
from workbench.study.sweeps import (
    ESTIMATOR_OPTIONS,
    Sweep,
    check_scenario_field,
    same_value_key,
    sweep_points,
    with_field,
    with_option,
)

# metric name -> (row columns, per axis?, unit, description)
METRICS: dict[str, tuple[str, bool, str, str]] = {
    "rms_whole": ("rms_whole", True, "m", "RMS position error over the whole run"),
    "rms_steady": ("rms_steady", True, "m", "RMS position error over the steady window"),
    "max_err": ("max_err", True, "m", "largest absolute position error"),
    "effort": ("effort", False, "N", "RMS of |tau| over the run"),
    "saturation": ("saturation", False, "share", "share of steps with an axis at the limit"),
    "step_time": ("step_us_mean", False, "us", "mean per-step controller compute time"),
}
DEFAULT_METRICS = ("rms_whole", "rms_steady")
MAX_SEEDS = 100_000
MAX_CELLS = 20000

TOP_KEYS = {
    "title": "study title (text, required)",
    "description": "a paragraph shown under the title (text)",
    "seeds": f"a count 1..{MAX_SEEDS} (seeds 0..n-1) or a list of distinct seeds >= 0",
    "baseline": "the controller label every other controller is compared with, per seed",
    "metrics": f"list of: {', '.join(METRICS)} (default: {', '.join(DEFAULT_METRICS)})",
    "steady_start": "start of the steady-state RMS window in s, for every scenario",
    "tau_max": "one thrust limit in N for the plant and every controller: each scenario's "
    "tau_max and the tau_limit option of a controller that has one (the MPC)",
    "scenario": "[[scenario]] entries: label, and name or base + scenario fields",
    "controller": "[[controller]] entries: label, name, options, estimator_options",
    "sweep": "[[sweep]] entries: field, values (their cartesian product)",
}
CONTROLLER_ORDER = ("label", "name", "options", ESTIMATOR_OPTIONS)
CONTROLLER_KEYS = set(CONTROLLER_ORDER)
SWEEP_KEYS = {"field", "values"}


class StudyError(UserError):
    """A bad study file: one line naming the file, the key, the value and what is allowed."""


@dataclass(frozen=True)
class ScenarioEntry:
    label: str
    data: dict[str, Any]  # scenario data as scenario_from_dict reads it
    default_name: str
    scenario: Scenario  # as built from `data` (before sweeps)


@dataclass(frozen=True)
class ControllerEntry:
    label: str
    spec: ControllerSpec


@dataclass(frozen=True)
class StudyFile:
    """The validated file; `cells()` expands it (quick mode, seeds override)."""

    path: Path
    title: str
    description: str
    seeds: tuple[int, ...]
    baseline: str
    metrics: tuple[str, ...]
    steady_start: float | None
    scenarios: tuple[ScenarioEntry, ...]
    controllers: tuple[ControllerEntry, ...]
    sweeps: tuple[Sweep, ...]
    sources: tuple[str, ...]  # controller files (absolute path:Class), for the registry

    @property
    def name(self) -> str:
        return self.path.stem


# --- reading ----------------------------------------------------------------------------------


def load_study_file(path: str | Path) -> StudyFile:
    """Read and validate a study file; every value of every sweep is built once here."""
    path = Path(path)
    where = path.name
    if path.is_dir():
        raise StudyError(f"study file {str(path)!r}: is a directory, expected a .toml file")
    try:
        data = tomllib.loads(path.read_text())
    except FileNotFoundError:
        raise StudyError(f"study file {str(path)!r}: not found") from None
    except OSError as exc:
        raise StudyError(f"study file {str(path)!r}: cannot be read ({exc.strerror})") from None
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise StudyError(f"{where}: not valid TOML ({exc})") from None
    return parse_study(data, path)


def parse_study(data: dict[str, Any], path: Path) -> StudyFile:
    where = path.name

    def fail(text: str) -> StudyError:
        return StudyError(f"{where}: {text}")

    unknown = sorted(set(data) - set(TOP_KEYS))
    if unknown:
        raise fail(f"{unknown[0]}: unknown key; allowed: {', '.join(TOP_KEYS)}")
    title = data.get("title")
    if title is None:
        raise fail("title: missing; every study needs a title (a non-empty string)")
    if not isinstance(title, str) or not title.strip():
        raise fail(f"title = {title!r}: expected a non-empty string")
    description = data.get("description", "")
    if not isinstance(description, str):
        raise fail(f"description = {description!r}: expected a string")
    seeds = parse_seeds(data.get("seeds", 20), "seeds", fail)
    metrics = data.get("metrics", list(DEFAULT_METRICS))
    if not isinstance(metrics, list) or not metrics:
        raise fail(f"metrics = {metrics!r}: expected a non-empty list of {', '.join(METRICS)}")
    for m in metrics:
        if m not in METRICS:
            raise fail(f"metrics: {m!r}: unknown metric; allowed: {', '.join(METRICS)}")
    if len(set(metrics)) != len(metrics):
        raise fail(f"metrics = {metrics!r}: a metric is listed twice")
    steady = data.get("steady_start")
    if steady is not None and (isinstance(steady, bool) or not isinstance(steady, int | float)):
        raise fail(f"steady_start = {steady!r}: expected a number of seconds")

    limit = _equal_limit(data, fail)
    scenarios = _scenarios(data.get("scenario"), path, steady, fail, limit)
    entries, sources, controllers = _controllers(data.get("controller"), path, fail, limit)
    labels = [c.label for c in controllers]
    baseline = data.get("baseline", labels[0])
    if baseline not in labels:
        raise fail(f"baseline = {baseline!r}: not a controller label; labels: {', '.join(labels)}")
    sweeps = _sweeps(data.get("sweep", []), scenarios, controllers, entries, steady, fail)
    n_cells = len(scenarios) * len(controllers)
    for s in sweeps:
        n_cells *= len(s.values)
    if n_cells > MAX_CELLS:
        raise fail(f"sweep: {n_cells} cells: allowed at most {MAX_CELLS}")
    study = StudyFile(
        path=path,
        title=title.strip(),
        description=description.strip(),
        seeds=seeds,
        baseline=baseline,
        metrics=tuple(metrics),
        steady_start=None if steady is None else float(steady),
        scenarios=tuple(scenarios),
        controllers=tuple(controllers),
        sweeps=tuple(sweeps),
        sources=tuple(sources),
    )
    _check_resets(study, entries, fail)
    return study


def _check_resets(study: StudyFile, entries: dict[str, Any], fail: Any) -> None:
    """Reset each built-in controller once per distinct control context of its cells: an
    option that does not fit a scenario (an MPC `ts` that is no multiple of the scenario's T)
    is a ControllerError in reset, and is one line here instead of every run failing. Other
    controllers are not run in this process (their reset is checked per run)."""
    builtin = builtin_entries()
    built: dict[str, Any] = {}
    seen: set[tuple[str, str]] = set()
    for cell in to_study(study).experiments[0].cells:
        name = cell.spec.name
        if name not in builtin or entries.get(name) != builtin[name]:
            continue
        key = cell.spec.key()
        if key not in built:
            try:
                built[key] = make_controller(cell.spec, entries)
            except Exception:  # noqa: BLE001 - reported per run, with the reason
                built[key] = None
        controller = built[key]
        if controller is None:
            continue
        ctx = control_context(cell.scenario, controller, np.random.default_rng(0))
        if (key, _context_key(ctx)) in seen:
            continue
        seen.add((key, _context_key(ctx)))
        try:
            controller.reset(ctx)
        except ControllerError as exc:
            labels = dict(cell.labels)
            label, scenario = labels.pop("controller"), labels.pop("scenario")
            point = "".join(f", {k} = {v!r}" for k, v in labels.items() if k != "T")
            raise fail(
                f"[[controller]] {label!r} on [[scenario]] {scenario!r} (T = {ctx.T:g} s{point}): "
                f"{exc}"
            ) from None
        except Exception:  # noqa: BLE001 - any other failure is the runs' to report
            continue


def _context_key(ctx: Any) -> str:
    """What a reset can depend on in a control context (its random generator aside)."""
    fields = [v for k, v in vars(ctx).items() if k != "rng"]
    return repr([np.asarray(v).tolist() if isinstance(v, np.ndarray) else v for v in fields])


def parse_seeds(value: Any, key: str, fail: Any) -> tuple[int, ...]:
    """A count (0..n-1) or an explicit list of distinct non-negative integers."""
    if isinstance(value, int) and not isinstance(value, bool):
        if not 1 <= value <= MAX_SEEDS:
            raise fail(f"{key} = {value!r}: allowed a count 1..{MAX_SEEDS} or a list of seeds")
        return tuple(range(value))
    if isinstance(value, list) and value:
        ok = all(isinstance(s, int) and not isinstance(s, bool) and 0 <= s < 2**63 for s in value)
        if ok and len(set(value)) == len(value) and len(value) <= MAX_SEEDS:
            return tuple(value)
    raise fail(
        f"{key} = {value!r}: allowed a count 1..{MAX_SEEDS} or a list of distinct integers >= 0"
    )


def _entries(value: Any, key: str, fail: Any) -> list[dict[str, Any]]:
    if value is None or (isinstance(value, list) and not value):
        raise fail(f"[[{key}]]: at least one entry is needed")
    if not isinstance(value, list) or not all(isinstance(v, dict) for v in value):
        raise fail(f"{key} = {value!r}: expected [[{key}]] tables")
    return value


def _label(entry: dict[str, Any], where: str, seen: set[str], fail: Any) -> str:
    label = entry.get("label")
    if not isinstance(label, str) or not label.strip():
        raise fail(f"{where} label = {label!r}: expected a non-empty string")
    if label in seen:
        raise fail(f"{where} label = {label!r}: duplicated label")
    seen.add(label)
    return label


def _equal_limit(data: dict[str, Any], fail: Any) -> float | None:
    """The top-level tau_max: one limit for the plant and every controller (a fair fight), or
    None. A sweep of tau_max would give the plant another limit than the controllers: refused."""
    value = data.get("tau_max")
    if value is None:
        return None
    if isinstance(value, bool) or not isinstance(value, int | float) or not 0 < value < 1e9:
        raise fail(f"tau_max = {value!r}: expected a number of N in (0, 1e9)")
    for i, sweep in enumerate(data.get("sweep", []) or [], 1):
        field = sweep.get("field", "") if isinstance(sweep, dict) else ""
        if field == "tau_max" or str(field).endswith(".tau_limit"):
            raise fail(
                f"[[sweep]] {i} field = {field!r}: not allowed with the top-level tau_max "
                "(one limit for everyone); remove one of them"
            )
    return float(value)


def _scenarios(
    value: Any, path: Path, steady: Any, fail: Any, limit: float | None = None
) -> list[ScenarioEntry]:
    out: list[ScenarioEntry] = []
    seen: set[str] = set()
    for i, entry in enumerate(_entries(value, "scenario", fail), 1):
        where = f"[[scenario]] {i}"
        label = _label(entry, where, seen, fail)
        where = f"[[scenario]] {i} ({label!r})"
        rest = {k: v for k, v in entry.items() if k != "label"}
        if "name" in rest:
            source = rest.pop("name")
            if rest:
                raise fail(
                    f"{where} {sorted(rest)[0]}: not allowed with name = {source!r} "
                    "(use base = ... to change fields of a built-in)"
                )
            data, default_name = _named_scenario(source, path, where, fail)
        else:
            if "base" not in rest:
                raise fail(
                    f"{where}: needs name = <built-in or file.toml>, or base = <built-in> plus "
                    f"fields; built-ins: {', '.join(builtin_scenarios())}"
                )
            # named by its label, so runs.csv and every table say which scenario a run is
            data, default_name = {**rest, "name": label}, label
        if limit is not None:
            if "tau_max" in data and data["tau_max"] != limit:
                raise fail(
                    f"{where} tau_max = {data['tau_max']!r}: differs from the top-level "
                    f"tau_max = {limit:g} (one limit for everyone); remove one of them"
                )
            data = {**data, "tau_max": limit}
        sc = _build(data, default_name, steady, lambda e, w=where: fail(f"{w} {e}"))
        out.append(ScenarioEntry(label, data, default_name, sc))
    return out


def _named_scenario(source: Any, path: Path, where: str, fail: Any) -> tuple[dict, str]:
    if not isinstance(source, str) or not source:
        raise fail(f"{where} name = {source!r}: expected a built-in name or a .toml path")
    if not source.endswith(".toml"):
        try:
            builtin_scenario(source)
        except ScenarioError as exc:
            raise fail(f"{where} name = {source!r}: {exc}") from None
        return {"base": source}, source
    file = (path.parent / source).resolve()
    try:
        return tomllib.loads(file.read_text()), file.stem
    except FileNotFoundError:
        raise fail(f"{where} name = {source!r}: no such file ({file})") from None
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise fail(f"{where} name = {source!r}: not valid TOML ({exc})") from None


def _build(data: dict[str, Any], default_name: str, steady: Any, fail: Any) -> Scenario:
    """The scenario validators, reused: any error is one line naming the scenario key.
    `fail` makes the error from the message, or is the text to put before it."""
    try:
        sc = scenario_from_dict(data, default_name=default_name)
        if steady is not None:
            sc = sc.with_(steady_start=float(steady))
    except ScenarioError as exc:
        if isinstance(fail, str):
            raise StudyError(f"{fail} {exc}") from None
        raise fail(str(exc)) from None
    return sc


def _controllers(value: Any, path: Path, fail: Any, limit: float | None = None):
    """(registry entries, controller file sources, entries of the file). With a top-level
    tau_max, a controller whose options have a `tau_limit` (its own thrust limit) gets it."""
    raw = _entries(value, "controller", fail)
    sources: list[str] = []
    for i, entry in enumerate(raw, 1):
        name = entry.get("name")
        if not isinstance(name, str) or not name:
            raise fail(f"[[controller]] {i} name = {name!r}: expected a name or path.py:Class")
        file, sep, cls = name.rpartition(":")
        if sep and file.endswith(".py"):
            found = (path.parent / file).resolve()
            if not found.is_file():
                raise fail(f"[[controller]] {i} name = {name!r}: file not found ({found})")
            sources.append(f"{found}:{cls}")
    try:
        entries = controller_entries(sources)
    except ControllerError as exc:
        raise fail(f"[[controller]]: {exc}") from None
    out: list[ControllerEntry] = []
    seen: set[str] = set()
    for i, entry in enumerate(raw, 1):
        where = f"[[controller]] {i}"
        label = _label(entry, where, seen, fail)
        unknown = sorted(set(entry) - CONTROLLER_KEYS)
        if unknown:
            raise fail(f"{where} {unknown[0]}: unknown key; allowed: {', '.join(CONTROLLER_ORDER)}")
        name = _registry_name(entry["name"], path, entries)
        if name not in entries:
            raise fail(
                f"{where} name = {entry['name']!r}: unknown controller; available: "
                f"{', '.join(sorted(entries))} (or path/to/file.py:ClassName)"
            )
        options = entry.get("options", {})
        if not isinstance(options, dict):
            raise fail(f"{where} options = {options!r}: expected a table")
        options = _with_estimator_options(entry, dict(options), f"{where} ({label!r})", fail)
        if limit is not None:
            options = _with_limit(options, entries[name], limit, f"{where} ({label!r})", fail)
        spec = ControllerSpec(name, options, label)
        _check_controller(spec, entries, f"{where} ({label!r}) options", fail)
        out.append(ControllerEntry(label, spec))
    return entries, sources, out


def _with_estimator_options(entry: dict[str, Any], options: dict, where: str, fail: Any) -> dict:
    """`estimator_options = {...}` beside `options`: the controller's estimator's own options
    (the same as options.estimator_options, which may not be given as well)."""
    if ESTIMATOR_OPTIONS not in entry:
        return options
    table = entry[ESTIMATOR_OPTIONS]
    if not isinstance(table, dict):
        raise fail(
            f"{where} {ESTIMATOR_OPTIONS} = {table!r}: expected a table of the estimator's "
            "options, e.g. { n_ensemble = 50 }"
        )
    if ESTIMATOR_OPTIONS in options:
        raise fail(
            f"{where} {ESTIMATOR_OPTIONS}: given twice (beside options and in options); keep one"
        )
    return {**options, ESTIMATOR_OPTIONS: dict(table)}


def _with_limit(options: dict, entry: Any, limit: float, where: str, fail: Any) -> dict:
    schema, _ = options_schema(entry.target())
    names = {f.name for f in dataclasses.fields(schema)} if schema is not None else set()
    if "tau_limit" not in names:
        return options  # it reads the plant's limit from ctx.tau_max, if at all
    if "tau_limit" in options and options["tau_limit"] != limit:
        raise fail(
            f"{where} options tau_limit = {options['tau_limit']!r}: differs from the top-level "
            f"tau_max = {limit:g} (one limit for everyone); remove one of them"
        )
    return {**options, "tau_limit": limit}


def _registry_name(text: str, path: Path, entries: dict[str, Any]) -> str:
    if text in entries:
        return text
    file, sep, cls = text.rpartition(":")
    if sep and file.endswith(".py"):
        wanted = f"{(path.parent / file).resolve()}:{cls}"
        for entry in entries.values():
            if entry.source.endswith(wanted) or getattr(entry, "origin", None) == wanted:
                return entry.name
    return text


def _check_controller(spec: ControllerSpec, entries: dict[str, Any], where: str, fail: Any):
    """A bad option is a one-line error before anything runs."""
    error = option_error(spec, entries)
    if error is not None:
        raise fail(f"{where}: {error}")


# --- sweeps -----------------------------------------------------------------------------------


def _sweeps(value, scenarios, controllers, entries, steady, fail) -> list[Sweep]:
    if not isinstance(value, list) or not all(isinstance(v, dict) for v in value):
        raise fail(f"sweep = {value!r}: expected [[sweep]] tables")
    out: list[Sweep] = []
    labels = {c.label: c for c in controllers}
    for i, entry in enumerate(value, 1):
        where = f"[[sweep]] {i}"
        unknown = sorted(set(entry) - SWEEP_KEYS)
        if unknown:
            raise fail(f"{where} {unknown[0]}: unknown key; allowed: field, values")
        name, values = entry.get("field"), entry.get("values")
        if not isinstance(name, str) or not name:
            raise fail(f"{where} field = {name!r}: expected a field name")
        where = f"[[sweep]] {i} field = {name!r}"
        if not isinstance(values, list) or not values:
            raise fail(f"{where} values = {values!r}: expected a non-empty list")
        if len({same_value_key(v) for v in values}) != len(values):
            raise fail(f"{where} values = {values!r}: a value is listed twice")
        if name in {s.field for s in out}:
            raise fail(f"{where}: the field is swept twice")
        sweep = Sweep(name, tuple(values))
        if sweep.controller is not None:
            label, option = sweep.controller
            if not label:
                first = next(iter(labels))
                raise fail(
                    f"{where}: expected controller.LABEL.OPTION (e.g. controller.{first}.lam, "
                    "or controller.LABEL.estimator_options.KEY)"
                )
            if label not in labels or not option:
                raise fail(
                    f"{where}: unknown controller label {label!r}; labels: {', '.join(labels)}"
                )
            c = labels[label]
            for v in values:
                spec = ControllerSpec(c.spec.name, with_option(c.spec.options, option, v), label)
                _check_controller(spec, entries, f"{where} value {v!r}", fail)
        else:
            check_scenario_field(name, where, fail)
            for sc in scenarios:
                for v in values:
                    data = with_field(sc.data, sc.scenario, name, v)
                    _build(
                        data,
                        sc.default_name,
                        steady,
                        lambda e, v=v, s=sc, w=where: fail(f"{w} value {v!r} ({s.label!r}) {e}"),
                    )
        out.append(sweep)
    return out


# --- expansion --------------------------------------------------------------------------------


def points(study: StudyFile) -> list[dict[str, Any]]:
    """The cartesian product of the sweeps, in file order ([{}] without sweeps)."""
    return sweep_points(study.sweeps)


def to_study(
    study: StudyFile, *, quick: bool = False, seeds: tuple[int, ...] | None = None
) -> Study:
    """The study's cells: sweep point x scenario x controller, every cell traced (seed 0).

    Labels are for display only; the report pairs cells by their grid position (meta.grid) and
    finds runs by scenario digest + controller spec key."""
    if seeds is None:
        seeds = study.seeds[:2] if quick else study.seeds
    cells: list[Cell] = []
    grid: list[dict[str, int]] = []
    for p, point in enumerate(points(study)):
        for j, entry in enumerate(study.scenarios):
            sc = entry.scenario
            where = f"{study.path.name}: sweep point {point} ({entry.label!r})"
            data = entry.data
            for name, value in point.items():
                if not name.startswith("controller."):
                    data = with_field(data, sc, name, value)
                    sc = _build(data, entry.default_name, study.steady_start, where)
            if quick:
                try:
                    sc = shortened(sc)
                except ScenarioError as exc:
                    raise StudyError(f"{where}: with --quick: {exc}") from None
            for k, ctrl in enumerate(study.controllers):
                opts = dict(ctrl.spec.options)
                for sweep in study.sweeps:
                    target = sweep.controller
                    if target is not None and target[0] == ctrl.label:
                        opts = with_option(opts, target[1], point[sweep.field])
                spec = ControllerSpec(ctrl.spec.name, opts, ctrl.label)
                labels = {"scenario": entry.label, **point, "controller": ctrl.label}
                grid.append({"cell": len(cells), "point": p, "scenario": j, "controller": k})
                cells.append(Cell(labels, sc, spec, tuple(seeds), traced=True))
    exp = Experiment(
        name=f"study_{study.name}",
        title=study.title,
        paper_ref="",
        kind="study",
        cells=tuple(cells),
        part="study",
        verdict=False,
        timed="step_time" in study.metrics,
    )
    meta = {
        "file": study.path.name,
        "baseline": study.baseline,
        "baseline_index": [c.label for c in study.controllers].index(study.baseline),
        "metrics": list(study.metrics),
        "steady_start": study.steady_start,
        "seeds": list(seeds),
        "scenarios": [e.label for e in study.scenarios],
        "controllers": [c.label for c in study.controllers],
        "sweeps": [{"field": s.field, "values": list(s.values)} for s in study.sweeps],
        "grid": grid,
        "quick": quick,
    }
    return Study(study.name, study.title, "study", (exp,), study.description, meta)
