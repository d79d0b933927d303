"""A JSON Schema of the study file, built from the same key tables the parser checks against,
for generated reference docs and editors. The parser (studyfile.py) stays the authority: value
ranges come from the scenario and controller validators, which a schema cannot express."""

from __future__ import annotations

import dataclasses
import math
from typing import Any

from workbench.sim.scenario import Scenario
from workbench.study.studyfile import (
    CONTROLLER_KEYS,
    DEFAULT_METRICS,
    MAX_SEEDS,
    METRICS,
    SWEEP_KEYS,
    TOP_KEYS,
)
from workbench.study.sweeps import SUB_TABLES, scenario_fields

SCHEMA_URL = "https://json-schema.org/draft/2020-12/schema"


def _field_schema(default: Any) -> dict[str, Any]:
    if isinstance(default, bool):
        return {"type": "boolean"}
    if isinstance(default, int):
        return {"type": "integer"}
    if isinstance(default, float):
        return {"type": ["number", "string"]} if math.isinf(default) else {"type": "number"}
    if isinstance(default, str):
        return {"type": "string"}
    if isinstance(default, tuple):
        return {"type": "array", "items": {"type": "number"}, "minItems": len(default)}
    return {}


def scenario_entry_schema() -> dict[str, Any]:
    """[[scenario]]: label + name, or label + base + any scenario field and sub-table."""
    base = Scenario()
    props: dict[str, Any] = {
        "label": {"type": "string", "minLength": 1, "description": "unique row label"},
        "name": {"type": "string", "description": "a built-in scenario or a scenario .toml"},
        "base": {"type": "string", "description": "the built-in scenario to change"},
    }
    for f in dataclasses.fields(Scenario):
        if f.name in SUB_TABLES or f.name == "name":
            continue
        props[f.name] = {**_field_schema(getattr(base, f.name)), "description": "scenario field"}
    props["noise_case"] = {"type": ["integer", "null"], "enum": [1, 2, 3, None]}
    for table in SUB_TABLES:
        props[table] = {"type": "object", "description": f"[scenario.{table}] sub-table"}
    return {
        "type": "object",
        "required": ["label"],
        "additionalProperties": False,
        "properties": props,
    }


def study_schema() -> dict[str, Any]:
    """The whole file; descriptions are the parser's own key docs (TOP_KEYS)."""

    def doc(key: str, schema: dict[str, Any]) -> dict[str, Any]:
        return {**schema, "description": TOP_KEYS[key]}

    controller = {
        "type": "object",
        "required": ["label", "name"],
        "additionalProperties": False,
        "properties": {
            "label": {"type": "string", "minLength": 1},
            "name": {"type": "string", "description": "registry name or path/to/file.py:Class"},
            "options": {"type": "object", "description": "values of the options' own types"},
            "estimator_options": {
                "type": "object",
                "description": "the options of the controller's estimator, checked by it",
            },
        },
    }
    sweep = {
        "type": "object",
        "required": sorted(SWEEP_KEYS),
        "additionalProperties": False,
        "properties": {
            "field": {
                "type": "string",
                "description": "one of "
                + ", ".join(scenario_fields())
                + ", controller.<label>.<option> or "
                "controller.<label>.estimator_options.<key>",
            },
            "values": {"type": "array", "minItems": 1},
        },
    }
    assert set(controller["properties"]) == CONTROLLER_KEYS
    return {
        "$schema": SCHEMA_URL,
        "title": "auv-workbench study file",
        "type": "object",
        "required": ["title", "scenario", "controller"],
        "additionalProperties": False,
        "properties": {
            "title": doc("title", {"type": "string", "minLength": 1}),
            "description": doc("description", {"type": "string"}),
            "seeds": doc(
                "seeds",
                {
                    "oneOf": [
                        {"type": "integer", "minimum": 1, "maximum": MAX_SEEDS},
                        {
                            "type": "array",
                            "items": {"type": "integer", "minimum": 0},
                            "minItems": 1,
                            "maxItems": MAX_SEEDS,
                            "uniqueItems": True,
                        },
                    ],
                    "default": 20,
                },
            ),
            "baseline": doc("baseline", {"type": "string"}),
            "metrics": doc(
                "metrics",
                {
                    "type": "array",
                    "items": {
                        "anyOf": [
                            {"enum": list(METRICS)},
                            {"type": "string", "pattern": r"\.py:[A-Za-z_][A-Za-z0-9_]*$"},
                            {"type": "string", "description": "an installed metric"},
                        ]
                    },
                    "minItems": 1,
                    "uniqueItems": True,
                    "default": list(DEFAULT_METRICS),
                },
            ),
            "steady_start": doc("steady_start", {"type": "number", "minimum": 0}),
            "tau_max": doc("tau_max", {"type": "number", "exclusiveMinimum": 0}),
            "scenario": doc(
                "scenario", {"type": "array", "minItems": 1, "items": scenario_entry_schema()}
            ),  # fmt: skip
            "controller": doc("controller", {"type": "array", "minItems": 1, "items": controller}),
            "sweep": doc("sweep", {"type": "array", "items": sweep}),
        },
    }
