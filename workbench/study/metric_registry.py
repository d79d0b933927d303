"""The metrics a study can show: the built-ins and a researcher's own.

Every metric declares its name, unit, whether lower is better, whether it is positive (its
statistics are then on the log scale: `workbench.report.intervals`) or signed, and whether it
has one value per axis (x, y, z) or one number. Where its values come from (`source`):
- "row": columns every run row holds (`workbench.sim.metrics.run_metrics`, at the full
  control rate);
- "derived": computed from row columns (the combined 3-D RMS), so old rows have it too;
- "trace": a function of the run's stored trace (every study run keeps one, every 0.1 s),
  computed when the report is rendered: adding such a metric to a finished study re-renders it
  without running a simulation;
- "timing": the serial timing pass (`step_time`), never the accuracy runs.

A researcher's metric is a function taking a `Trace` and returning a number or one per axis,
named in a study file's `metrics` as `path/to/file.py:function` (relative to the study file)
or, from an installed distribution, by its name in the entry point group
`auv_workbench.metrics`. It declares itself with the `metric` decorator:

    from workbench import metric

    @metric(unit="m", lower_is_better=True)
    def final_error(trace):
        return abs(trace.eta_r[-1] - trace.eta[-1])     # one value per axis
"""

from __future__ import annotations

import importlib.metadata
import importlib.util
import math
import re
import sys
from collections.abc import Callable
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

from workbench.errors import UserError
from workbench.sim.controller_loading import file_module_name
from workbench.sim.metric_defs import DEFAULT_SETTLING_BAND, SETTLING_BANDS, band_name

AXES = ("x", "y", "z")
ENTRY_POINT_GROUP = "auv_workbench.metrics"
_NAME = re.compile(r"^[A-Za-z][A-Za-z0-9_]*$")
MetricFunction = Callable[[Any], Any]


@dataclass(frozen=True)
class Metric:
    """One metric: what it is called, measured in, and which way is better."""

    name: str
    unit: str
    lower_is_better: bool = True
    positive: bool = True  # > 0 for every run: log-scale statistics; False: linear
    per_axis: bool = False
    description: str = ""
    source: str = "row"
    stem: str = ""  # the run-row column (or its stem + _x/_y/_z); default: the name
    function: MetricFunction | None = None  # source "trace": Trace -> number or 3 numbers
    origin: str = "built-in"  # "built-in", "path.py:function" or "entry point NAME"
    shape_known: bool = True  # False: a function that did not say; its values decide

    def columns(self) -> list[str]:
        """The run-table columns this metric fills: one, or one per axis."""
        stem = self.stem or self.name
        return [f"{stem}_{a}" for a in AXES] if self.per_axis else [stem]


def metric(
    name: str | None = None,
    *,
    unit: str,
    lower_is_better: bool = True,
    positive: bool = True,
    per_axis: bool | None = None,
    description: str = "",
) -> Callable[[MetricFunction], MetricFunction]:
    """Declare a function of a `Trace` as a study metric (its name defaults to the function's;
    `per_axis` None: decided by what it returns, three values or one)."""

    def wrap(fn: MetricFunction) -> MetricFunction:
        fn.metric_name = name or fn.__name__  # type: ignore[attr-defined]
        fn.unit = unit  # type: ignore[attr-defined]
        fn.lower_is_better = lower_is_better  # type: ignore[attr-defined]
        fn.positive = positive  # type: ignore[attr-defined]
        fn.per_axis = per_axis  # type: ignore[attr-defined]
        fn.description = description or (fn.__doc__ or "").strip().split("\n")[0]  # type: ignore[attr-defined]
        return fn

    return wrap


def _builtins() -> dict[str, Metric]:
    m = [
        Metric("rms_whole", "m", per_axis=True, description="RMS position error, whole run"),
        Metric("rms_steady", "m", per_axis=True, description="RMS position error, steady window"),
        Metric(
            "rms_whole_3d",
            "m",
            source="derived",
            description="RMS of the 3-D position error |e|, whole run",
        ),
        Metric(
            "rms_steady_3d",
            "m",
            source="derived",
            description="RMS of the 3-D position error |e|, steady window",
        ),
        Metric("max_err", "m", per_axis=True, description="largest absolute position error"),
        Metric("iae", "m s", per_axis=True, description="integral of |e| dt"),
        Metric("ise", "m^2 s", per_axis=True, description="integral of e^2 dt"),
        Metric("itae", "m s^2", per_axis=True, description="integral of t |e| dt"),
        *(
            Metric(
                band_name(b),
                "s",
                per_axis=True,
                description=f"time after which |e| stays within {b * 100:g} % of the move",
            )
            for b in SETTLING_BANDS
        ),
        Metric(
            "overshoot",
            "share",
            positive=False,
            per_axis=True,
            description="largest excursion past the final reference, over the move",
        ),
        Metric("effort", "N", description="RMS of |tau| over the run"),
        Metric("energy", "J", stem="energy_abs", description="integral of |tau . v| dt"),
        Metric("energy_sq", "N^2 s", description="integral of |tau|^2 dt"),
        Metric("chattering", "N", description="total variation of the command, sum |dtau|"),
        Metric(
            "saturation",
            "share",
            positive=False,
            description="share of steps with an axis at the thruster limit",
        ),
        Metric(
            "step_time",
            "us",
            source="timing",
            stem="step_us_mean",
            description="per-step controller compute time (serial timing pass)",
        ),
    ]
    return {x.name: x for x in m}


BUILTINS: dict[str, Metric] = _builtins()
DEFAULT_METRICS = ("rms_whole", "rms_steady")
assert band_name(DEFAULT_SETTLING_BAND) in BUILTINS


def derived_values(metric_: Metric, rows: Any) -> Any:
    """The values of a "derived" metric from a runs DataFrame (a pandas Series): the 3-D RMS
    is sqrt(sum of the per-axis mean squares) over the same window, exactly."""
    import numpy as np

    kind = metric_.name.removeprefix("rms_").removesuffix("_3d")
    cols = [f"rms_{kind}_{a}" for a in AXES]
    if not all(c in rows for c in cols):
        return rows.index.to_series().map(lambda _: math.nan).astype(float)
    return np.sqrt((rows[cols].astype(float) ** 2).sum(axis=1, min_count=3))


# --- a researcher's metrics -------------------------------------------------------------------


def is_file_spec(text: str) -> bool:
    file, sep, fn = text.rpartition(":")
    return bool(sep) and file.endswith(".py") and bool(fn)


def resolve_spec(text: str, base: Path) -> str:
    """A study file's `path.py:function` with the path made absolute (relative to `base`)."""
    file, _, fn = text.rpartition(":")
    return f"{(base / file).resolve()}:{fn}"


def load_metric(spec: str) -> Metric:
    """The metric a spec names: a built-in name, an absolute `path.py:function`, or an entry
    point name of `auv_workbench.metrics`. A bad one is a `UserError` naming it."""
    if spec in BUILTINS:
        return BUILTINS[spec]
    if is_file_spec(spec):
        file, _, fn_name = spec.rpartition(":")
        module = _load_file(file, spec)
        fn = getattr(module, fn_name, None)
        if fn is None:
            found = sorted(n for n, v in vars(module).items() if hasattr(v, "metric_name"))
            hint = f"; metrics there: {', '.join(found)}" if found else ""
            raise UserError(f"metric {spec!r}: no function {fn_name!r} in {file}{hint}")
        return from_function(fn, spec)
    eps = {ep.name: ep for ep in importlib.metadata.entry_points(group=ENTRY_POINT_GROUP)}
    if spec in eps:
        try:
            fn = eps[spec].load()
        except Exception as exc:  # noqa: BLE001 - an installed plug-in, reported in one line
            raise UserError(
                f"metric {spec!r}: import failed: {type(exc).__name__}: {exc}"
            ) from None
        return from_function(fn, f"entry point {spec}")
    allowed = ", ".join([*BUILTINS, *sorted(eps)])
    raise UserError(
        f"metric {spec!r}: unknown metric; allowed: {allowed}, or path/to/file.py:function "
        f"(or an installed metric, entry point group {ENTRY_POINT_GROUP})"
    )


def from_function(fn: Any, origin: str) -> Metric:
    """The `Metric` a decorated function (or one with the same attributes) declares."""
    if not callable(fn):
        raise UserError(f"metric {origin!r}: is a {type(fn).__name__}, not a function")
    unit = getattr(fn, "unit", None)
    if not isinstance(unit, str):
        raise UserError(
            f"metric {origin!r}: declares no unit; decorate it with "
            "@workbench.metric(unit=..., lower_is_better=...)"
        )
    name = getattr(fn, "metric_name", None) or getattr(fn, "__name__", "")
    if not isinstance(name, str) or not _NAME.match(name):
        raise UserError(f"metric {origin!r}: name {name!r}: expected letters, digits and _")
    if name in BUILTINS:
        raise UserError(f"metric {origin!r}: name {name!r} is a built-in metric; choose another")
    lower = getattr(fn, "lower_is_better", True)
    positive = getattr(fn, "positive", True)
    for key, value in (("lower_is_better", lower), ("positive", positive)):
        if not isinstance(value, bool):
            raise UserError(f"metric {origin!r}: {key} = {value!r}: expected true or false")
    per_axis = getattr(fn, "per_axis", None)
    return Metric(
        name=name,
        unit=unit,
        lower_is_better=lower,
        positive=positive,
        per_axis=bool(per_axis),
        shape_known=per_axis is not None,
        description=str(getattr(fn, "description", "") or ""),
        source="trace",
        stem=f"user_{name}",
        function=fn,
        origin=origin,
    )


def with_shape(m: Metric, per_axis: bool) -> Metric:
    """The metric with its shape fixed by what its function returned (per_axis undeclared)."""
    return replace(m, per_axis=per_axis, shape_known=True)


def _load_file(file: str, spec: str) -> Any:
    """Execute a metric file as a module, once per process for the same path and content."""
    path = Path(file)
    if not path.is_file():
        raise UserError(f"metric {spec!r}: file not found ({file})")
    mod_name = file_module_name(path, "_auv_metric")
    if mod_name in sys.modules:
        return sys.modules[mod_name]
    found = importlib.util.spec_from_file_location(mod_name, path)
    if found is None or found.loader is None:
        raise UserError(f"metric {spec!r}: cannot be loaded as a Python module")
    module = importlib.util.module_from_spec(found)
    sys.modules[mod_name] = module
    try:
        found.loader.exec_module(module)
    except Exception as exc:  # noqa: BLE001 - the user's file, reported in one line
        del sys.modules[mod_name]
        raise UserError(f"metric {spec!r}: import failed: {type(exc).__name__}: {exc}") from None
    return module


def study_metrics(meta: dict[str, Any]) -> tuple[list[Metric], dict[str, str]]:
    """The metrics a study's manifest lists, in order, and a reason for each that cannot be
    loaded now (its file gone or broken): a report shows the reason and everything else."""
    specs = meta.get("metric_specs") or {}
    out: list[Metric] = []
    broken: dict[str, str] = {}
    for name in meta.get("metrics", []):
        try:
            out.append(load_metric(specs.get(name, name)))
        except UserError as exc:
            broken[name] = str(exc)
            out.append(Metric(name, "", source="trace", stem=f"user_{name}", origin="broken"))
    return out, broken
