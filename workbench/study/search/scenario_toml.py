"""Scenario data as a TOML scenario file (the format `load_scenario` reads): numbers, text,
true/false, lists of them, and sub-tables (`[vehicle]`, `[noise]`, `[reference]`)."""

from __future__ import annotations

import json
import math
from collections.abc import Mapping
from typing import Any


def _value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if math.isnan(v):
            return "nan"
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        return repr(v)
    if isinstance(v, str):
        return json.dumps(v)  # a TOML basic string is a JSON string
    if isinstance(v, list | tuple):
        return "[" + ", ".join(_value(x) for x in v) + "]"
    if v is None:
        raise ValueError("TOML has no null")
    if hasattr(v, "item"):  # a numpy scalar
        return _value(v.item())
    raise ValueError(f"cannot write {type(v).__name__} as TOML")


def _key(k: str) -> str:
    bare = k.replace("_", "").replace("-", "").isalnum() and k.isascii()
    return k if bare else json.dumps(k)


def scenario_toml(data: Mapping[str, Any], comment: str = "") -> str:
    """The data as TOML text: scalars first, then one table per sub-table (None values
    left out: the scenario's default applies)."""
    lines = [f"# {line}" for line in comment.splitlines()] if comment else []
    tables = {k: v for k, v in data.items() if isinstance(v, Mapping)}
    for k, v in data.items():
        if k not in tables and v is not None:
            lines.append(f"{_key(k)} = {_value(v)}")
    for name, table in tables.items():
        lines += ["", f"[{_key(name)}]"]
        for k, v in table.items():
            if v is not None:
                lines.append(f"{_key(k)} = {_value(v)}")
    return "\n".join(lines) + "\n"
