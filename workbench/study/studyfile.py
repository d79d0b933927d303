"""A researcher's study file (TOML): parse, validate, and expand its sweeps into cells.

Read with tomllib: nothing in the file is executed except the controller files it names
(`path.py:Class`, relative to the study file). Every error is one `StudyError` line naming the
file, the key, the value and what is allowed; the scenario and controller validators are reused
(each sweep value builds its scenario or controller at load time), never duplicated here.
The reading is split by table: studyfile_model.py (keys and the result), studyfile_scenarios.py,
studyfile_controllers.py, studyfile_sweeps.py, studyfile_metrics.py, and studyfile_expand.py
(the cells); their
public names are importable from here.

    title = "Helix under a current"        # required
    description = "..."                     # optional
    seeds = 20                              # a count (seeds 0..n-1) or a list of seeds
    baseline = "TDC"                        # a controller label (default: the first controller)
    metrics = ["rms_whole", "rms_steady"]   # see METRICS, or "my_metrics.py:function"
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

import tomllib
from pathlib import Path
from typing import Any

from workbench.study.studyfile_controllers import read_controllers
from workbench.study.studyfile_expand import points, to_study
from workbench.study.studyfile_metrics import read_metrics
from workbench.study.studyfile_model import (
    CONTROLLER_KEYS,
    CONTROLLER_ORDER,
    DEFAULT_METRICS,
    MAX_CELLS,
    MAX_SEEDS,
    METRICS,
    SWEEP_KEYS,
    TOP_KEYS,
    ControllerEntry,
    ScenarioEntry,
    StudyError,
    StudyFile,
)
from workbench.study.studyfile_resets import check_resets
from workbench.study.studyfile_scenarios import equal_limit, read_scenarios
from workbench.study.studyfile_sweeps import read_sweeps

__all__ = [
    "CONTROLLER_KEYS",
    "CONTROLLER_ORDER",
    "DEFAULT_METRICS",
    "MAX_CELLS",
    "MAX_SEEDS",
    "METRICS",
    "SWEEP_KEYS",
    "TOP_KEYS",
    "ControllerEntry",
    "ScenarioEntry",
    "StudyError",
    "StudyFile",
    "load_study_file",
    "parse_seeds",
    "parse_study",
    "points",
    "to_study",
]

# --- reading ----------------------------------------------------------------------------------


def load_study_file(path: str | Path) -> StudyFile:
    """Read and validate a study file; every value of every sweep is built once here."""
    path = Path(path)
    return parse_study(read_study_toml(path), path)


def read_study_toml(path: str | Path) -> dict[str, Any]:
    """A study file's TOML (a plain study, a search or a fit), or one line saying why not."""
    path = Path(path)
    if path.is_dir():
        raise StudyError(f"study file {str(path)!r}: is a directory, expected a .toml file")
    try:
        return tomllib.loads(path.read_text())
    except FileNotFoundError:
        raise StudyError(f"study file {str(path)!r}: not found") from None
    except OSError as exc:
        raise StudyError(f"study file {str(path)!r}: cannot be read ({exc.strerror})") from None
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise StudyError(f"{path.name}: not valid TOML ({exc})") from None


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
    metrics, metric_specs = read_metrics(data.get("metrics", list(DEFAULT_METRICS)), path, fail)
    steady = data.get("steady_start")
    if steady is not None and (isinstance(steady, bool) or not isinstance(steady, int | float)):
        raise fail(f"steady_start = {steady!r}: expected a number of seconds")

    limit = equal_limit(data, fail)
    scenarios = read_scenarios(data.get("scenario"), path, steady, fail, limit)
    entries, sources, controllers = read_controllers(data.get("controller"), path, fail, limit)
    labels = [c.label for c in controllers]
    baseline = data.get("baseline", labels[0])
    if baseline not in labels:
        raise fail(f"baseline = {baseline!r}: not a controller label; labels: {', '.join(labels)}")
    sweeps = read_sweeps(data.get("sweep", []), scenarios, controllers, entries, steady, fail)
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
        metric_specs=metric_specs,
    )
    check_resets(study, entries, fail)
    return study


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
