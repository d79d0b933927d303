"""What `list --verbose` and the generated reference show of a controller or an estimator:
its options (name, type, default) and whether it steps many seeds at once."""

from __future__ import annotations

import dataclasses
import typing
from typing import Any

from controllers.estimator_registry import NAMESPACE, EstimatorEntry
from workbench.sim.controller_options import (
    carries_estimator,
    estimator_aliases,
    options_schema,
    type_name,
)
from workbench.sim.controller_spec import ControllerEntry


def describe(entry: ControllerEntry) -> list[tuple[str, str, str]]:
    """(option, type, default) for `list --verbose`; ('**options', 'any', ...) if undeclared.
    A law's deprecated flat names of estimator options are listed as aliases."""
    schema, defaults = options_schema(entry.target())
    if schema is None:
        return [("**options", "any", "checked by the controller")]
    rows = _dataclass_rows(schema, defaults)
    if carries_estimator(schema):
        rows = [
            (o, "table", "{} (the estimator's own options, see Estimators)")
            if o == NAMESPACE
            else (o, k, d)
            for o, k, d in rows
        ]
    for alias in estimator_aliases(schema):
        rows.append((alias, "deprecated", f"{NAMESPACE}.{alias}"))
    return rows + renamed_rows(schema)


def describe_estimator(entry: EstimatorEntry) -> list[tuple[str, str, str]]:
    """(option, type, default) of an estimator's options class: what estimator_options takes,
    its renamed options and values last (deprecated, the new spelling as the default)."""
    return _dataclass_rows(entry.options_class, {}) + renamed_rows(entry.options_class)


def renamed_rows(schema: type) -> list[tuple[str, str, str]]:
    """Old names and values still accepted (controllers.renamed), each with its new spelling."""
    rows = [(old, "deprecated", new) for old, new in getattr(schema, "renamed_options", {}).items()]
    for name, values in getattr(schema, "renamed_values", {}).items():
        rows += [
            (f"{name}={old!r}", "deprecated", f"{name}={new!r}") for old, new in values.items()
        ]
    return rows


def _dataclass_rows(schema: type, defaults: dict[str, Any]) -> list[tuple[str, str, str]]:
    hints = typing.get_type_hints(schema)
    rows = []
    for f in dataclasses.fields(schema):
        if f.name in defaults:
            default = repr(defaults[f.name])
        elif f.default is not dataclasses.MISSING:
            default = repr(f.default)
        elif f.default_factory is not dataclasses.MISSING:
            default = repr(f.default_factory())
        else:
            default = "(required)"
        rows.append((f.name, type_name(hints.get(f.name, Any)), default))
    return rows


def batch_support(entry: ControllerEntry) -> str:
    """Whether the controller steps many seeds at once (`list --verbose`, the reference)."""
    target = entry.target()
    if not (
        callable(getattr(target, "reset_batch", None))
        and callable(getattr(target, "step_batch", None))
    ):
        return "no: runs per seed"
    schema, _ = options_schema(target)
    if carries_estimator(schema):
        return "yes, with an estimator that has a batch version (else per seed)"
    return "yes"
