"""The `metrics` of a study file: built-in names, `path.py:function` (relative to the study
file) or installed metrics, each loaded once here so a missing file or a function without a
declared unit is one line before anything runs (workbench.study.metric_registry)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from workbench.errors import UserError
from workbench.study.metric_registry import is_file_spec, load_metric, resolve_spec
from workbench.study.studyfile_model import METRICS


def read_metrics(
    value: Any, path: Path, fail: Any
) -> tuple[list[str], tuple[tuple[str, str], ...]]:
    """The metric names of the file, and the spec of each that is not built-in."""
    if not isinstance(value, list) or not value or not all(isinstance(m, str) for m in value):
        raise fail(
            f"metrics = {value!r}: expected a non-empty list of {', '.join(METRICS)} or "
            "path.py:function"
        )
    names: list[str] = []
    specs: list[tuple[str, str]] = []
    for m in value:
        spec = resolve_spec(m, path.parent) if is_file_spec(m) else m
        try:
            loaded = load_metric(spec)
        except UserError as exc:
            raise fail(str(exc).replace(f"metric {spec!r}", f"metrics: {m!r}")) from None
        if loaded.name in names:
            raise fail(f"metrics = {value!r}: the metric {loaded.name!r} is listed twice")
        names.append(loaded.name)
        if loaded.origin != "built-in":
            specs.append((loaded.name, spec))
    return names, tuple(specs)
