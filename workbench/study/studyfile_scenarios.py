"""The [[scenario]] entries of a study file, and the top-level tau_max that every scenario and
controller shares. The scenario validators are reused (each entry builds its scenario here)."""

from __future__ import annotations

import tomllib
from pathlib import Path
from typing import Any

from workbench.errors import ScenarioError
from workbench.sim.scenario import (
    Scenario,
    builtin_scenario,
    builtin_scenarios,
    scenario_from_dict,
)
from workbench.study.studyfile_model import ScenarioEntry, StudyError


def table_entries(value: Any, key: str, fail: Any) -> list[dict[str, Any]]:
    if value is None or (isinstance(value, list) and not value):
        raise fail(f"[[{key}]]: at least one entry is needed")
    if not isinstance(value, list) or not all(isinstance(v, dict) for v in value):
        raise fail(f"{key} = {value!r}: expected [[{key}]] tables")
    return value


def entry_label(entry: dict[str, Any], where: str, seen: set[str], fail: Any) -> str:
    label = entry.get("label")
    if not isinstance(label, str) or not label.strip():
        raise fail(f"{where} label = {label!r}: expected a non-empty string")
    if label in seen:
        raise fail(f"{where} label = {label!r}: duplicated label")
    seen.add(label)
    return label


def equal_limit(data: dict[str, Any], fail: Any) -> float | None:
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


def read_scenarios(
    value: Any, path: Path, steady: Any, fail: Any, limit: float | None = None
) -> list[ScenarioEntry]:
    out: list[ScenarioEntry] = []
    seen: set[str] = set()
    for i, entry in enumerate(table_entries(value, "scenario", fail), 1):
        where = f"[[scenario]] {i}"
        label = entry_label(entry, where, seen, fail)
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
        sc = build_scenario(data, default_name, steady, lambda e, w=where: fail(f"{w} {e}"))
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


def build_scenario(data: dict[str, Any], default_name: str, steady: Any, fail: Any) -> Scenario:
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
