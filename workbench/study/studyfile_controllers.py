"""The [[controller]] entries of a study file: registry names (controller files registered
first), options and estimator options, each controller built once so a bad option is one line."""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Any

from controllers.base import ControllerError
from workbench.sim.controller_options import options_schema
from workbench.sim.registry import ControllerSpec, controller_entries, option_error
from workbench.study.studyfile_model import CONTROLLER_KEYS, CONTROLLER_ORDER, ControllerEntry
from workbench.study.studyfile_scenarios import entry_label, table_entries
from workbench.study.sweeps import ESTIMATOR_OPTIONS


def read_controllers(value: Any, path: Path, fail: Any, limit: float | None = None):
    """(registry entries, controller file sources, entries of the file). With a top-level
    tau_max, a controller whose options have a `tau_limit` (its own thrust limit) gets it."""
    raw = table_entries(value, "controller", fail)
    sources: list[str] = []
    where_of: dict[str, str] = {}  # source -> "[[controller]] i ('label')"
    for i, entry in enumerate(raw, 1):
        name = entry.get("name")
        if not isinstance(name, str) or not name:
            raise fail(f"[[controller]] {i} name = {name!r}: expected a name or path.py:Class")
        file, sep, cls = name.rpartition(":")
        if sep and file.endswith(".py"):
            source = f"{(path.parent / file).resolve()}:{cls}"
            sources.append(source)
            label = entry.get("label")
            where_of.setdefault(source, f"[[controller]] {i}" + (f" ({label!r})" if label else ""))
    try:
        entries = controller_entries(sources)
    except ControllerError as exc:
        raise fail(f"{_failing_source(sources, where_of)} name: {exc}") from None
    out: list[ControllerEntry] = []
    seen: set[str] = set()
    for i, entry in enumerate(raw, 1):
        where = f"[[controller]] {i}"
        label = entry_label(entry, where, seen, fail)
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
        check_controller(spec, entries, f"{where} ({label!r}) options", fail)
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


def _failing_source(sources: list[str], where_of: dict[str, str]) -> str:
    """Which [[controller]] entry's file does not load (index and label), found by loading
    each file alone; '[[controller]]' if each loads alone (two files clash)."""
    for source in sources:
        try:
            controller_entries([source])
        except ControllerError:
            return where_of[source]
    return "[[controller]]"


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


def check_controller(spec: ControllerSpec, entries: dict[str, Any], where: str, fail: Any):
    """A bad option is a one-line error before anything runs."""
    error = option_error(spec, entries)
    if error is not None:
        raise fail(f"{where}: {error}")
