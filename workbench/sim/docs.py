"""docs/reference.md, generated from the code (`python -m workbench docs`), never hand-copied.

Every value comes from a dataclass field, its declared metadata (unit, meaning, `Range`), a
docstring or the controller registry, so the reference cannot drift from what the code
accepts; tests/test_docs.py fails when the committed file is out of date.
"""

from __future__ import annotations

import dataclasses
import inspect
import math
import typing
from typing import Any

from controllers import base as controller_base
from controllers import estimator_registry
from controllers.estimator_registry import estimator_entries
from workbench.sim.controller_listing import renamed_rows
from workbench.sim.model import VehicleParams
from workbench.sim.noise import PAPER_CASES, PROCESS_NOISE_MODES
from workbench.sim.reference import REFERENCE_KINDS
from workbench.sim.registry import batch_support, builtin_entries, describe
from workbench.sim.scenario import Scenario, builtin_scenarios


def reference_markdown() -> str:
    parts = [
        "# Reference (generated)\n",
        "Written by `python -m workbench docs` from the code; do not edit by hand (a test "
        "fails when this file is out of date). Units are SI; per-axis values are (x, y, z) "
        "= (surge, sway, heave).\n",
        scenario_section(),
        noise_section(),
        reference_section(),
        vehicle_section(),
        vehicle_preset_section(),
        interface_section(),
        estimator_section(),
        controller_section(),
        builtin_scenario_section(),
    ]
    return "\n".join(parts)


def table(columns: list[str], rows: list[list[str]]) -> str:
    def cell(text: str) -> str:
        return str(text).replace("|", "\\|").replace("\n", " ")

    lines = ["| " + " | ".join(columns) + " |", "|" + "|".join("---" for _ in columns) + "|"]
    lines += ["| " + " | ".join(cell(c) for c in row) + " |" for row in rows]
    return "\n".join(lines) + "\n"


def type_name(hint: Any) -> str:
    origin, args = typing.get_origin(hint), typing.get_args(hint)
    if origin is typing.Literal:
        return " or ".join(repr(c) for c in args)
    if origin is tuple:
        return "(" + ", ".join("..." if a is Ellipsis else type_name(a) for a in args) + ")"
    if args and all(isinstance(a, type) and dataclasses.is_dataclass(a) for a in args):
        return "table"  # a union of dataclasses (the reference kinds)
    if args:
        return " or ".join(type_name(a) for a in args)
    if hint is type(None):
        return "None"
    return str(getattr(hint, "__name__", None) or hint).replace("typing.", "")


def default_text(f: dataclasses.Field) -> str:
    if f.default is not dataclasses.MISSING:
        value = f.default
    elif f.default_factory is not dataclasses.MISSING:
        value = f.default_factory()
    else:
        return "(required)"
    if isinstance(value, float) and math.isinf(value):
        return "inf"
    if dataclasses.is_dataclass(value):
        return type(value).__name__
    return f"`{value!r}`"


def first_paragraph(obj: Any) -> str:
    doc = inspect.getdoc(obj) or ""
    return " ".join(doc.split("\n\n")[0].split())


def _allowed(f: dataclasses.Field) -> list[str]:
    """[allowed range, unit] from the field's declared metadata ('' where none is declared)."""
    r = f.metadata.get("range")
    return [r.text() if r is not None else "", f.metadata.get("unit", "")]


def scenario_section() -> str:
    hints = typing.get_type_hints(Scenario)
    rows = []
    for f in dataclasses.fields(Scenario):
        row = [f"`{f.name}`", type_name(hints[f.name]), default_text(f), *_allowed(f)]
        rows.append([*row, f.metadata.get("doc", "")])
    return (
        "## Scenario fields\n\n"
        + first_paragraph(Scenario)
        + ' Top-level keys of a scenario TOML file (plus `base = "paper-case1"` to start from '
        "a built-in); `load_scenario(name, **overrides)` takes the same names. A bound named "
        "after a field is that field's value.\n\n"
        + table(["field", "type", "default", "allowed", "unit", "meaning"], rows)
    )


def noise_section() -> str:
    rows = [[str(case), str(list(n.q)), str(list(n.r))] for case, n in PAPER_CASES.items()]
    return (
        "## Noise: table `[noise]`\n\n"
        "Keys: `case` (1, 2 or 3), or `q` and `r` (3 variances each, finite and >= 0), and "
        f"`mode` (one of {', '.join(f'`{m}`' for m in PROCESS_NOISE_MODES)}: how Q enters the "
        "plant). The paper's cases:\n\n" + table(["case", "Q (process)", "R (measurement)"], rows)
    )


def reference_section() -> str:
    out = [
        "## Reference kinds: table `[reference]`\n",
        '`kind = "..."` and that kind\'s parameters (all optional, defaults below).\n',
    ]
    for kind, cls in REFERENCE_KINDS.items():
        hints = typing.get_type_hints(cls)
        rows = [
            [f"`{f.name}`", type_name(hints[f.name]), default_text(f), *_allowed(f)]
            for f in dataclasses.fields(cls)
            if f.init
        ]
        out.append(f"### `{kind}`\n\n{first_paragraph(cls)}\n")
        columns = ["parameter", "type", "default", "allowed", "unit"]
        out.append(table(columns, rows) if rows else "No parameters.\n")
    return "\n".join(out)


def vehicle_section() -> str:
    rows = [
        [f"`{f.name}`", default_text(f), *_allowed(f), f.metadata.get("doc", "")]
        for f in dataclasses.fields(VehicleParams)
    ]
    return (
        "## Vehicle parameters (Table 2): table `[vehicle]`\n\n"
        + first_paragraph(VehicleParams)
        + " The plant integrates these scaled by `added_mass_scale`, `drag_scale` and "
        "`buoyancy_scale`; controllers are told the nominal values only.\n\n"
        + table(["parameter", "value", "allowed", "unit", "meaning"], rows)
    )


def vehicle_preset_section() -> str:
    from workbench.sim.vehicles import DEFAULT, presets

    known = presets()
    names = [
        f.name for f in dataclasses.fields(VehicleParams) if f.name not in ("I_r", "k_r", "k_rr")
    ]
    rows = [[f"`{n}`", *(f"{getattr(p.params, n):g}" for p in known.values())] for n in names]
    sources = "".join(
        f"- `{p.name}`: {p.description}. Source: {p.source}. Conversion: {p.conversion}.\n"
        for p in known.values()
    )
    return (
        '## Vehicle presets: `vehicle = "NAME"`\n\n'
        f'A scenario names a published vehicle with `vehicle = "NAME"` (default `{DEFAULT}`), '
        'or takes one and overrides fields with `[vehicle]` `preset = "NAME"` and the fields. '
        "Model-based controllers are told the preset's values as the nominal vehicle. The numbers "
        "live in `workbench/data/vehicles.toml`, each preset's source beside them.\n\n"
        + table(["parameter", *(f"`{n}`" for n in known)], rows)
        + "\n"
        + sources
    )


def _dataclass_rows(cls: type) -> list[list[str]]:
    hints = typing.get_type_hints(cls)
    return [[f"`{f.name}`", type_name(hints[f.name])] for f in dataclasses.fields(cls)]


def interface_section() -> str:
    ctx_doc = first_paragraph(controller_base.ControlContext)
    obs_doc = first_paragraph(controller_base.Observation)
    obs_rows = [
        [f"`{name}`", type_name(hint)]
        for name, hint in typing.get_type_hints(controller_base.Observation).items()
    ]
    est = controller_base.Estimator
    update_sig = str(inspect.signature(est.update)).replace("'", "")
    paragraphs = (inspect.getdoc(estimator_registry) or "").split("\n\n")
    protocol = next((p for p in paragraphs if p.startswith("Protocol")), "")
    return (
        "## The controller interface\n\n"
        + (inspect.getdoc(controller_base.Controller) or "").replace("\n", "  \n")
        + "\n\n### ControlContext (handed to `reset`)\n\n"
        + ctx_doc
        + "\n\n"
        + table(["field", "type"], _dataclass_rows(controller_base.ControlContext))
        + "\n### Observation (handed to `step`)\n\n"
        + obs_doc
        + "\n\n"
        + table(["field", "type"], obs_rows)
        + "\n### Estimator\n\n"
        + first_paragraph(est)
        + f"\n\n`update{update_sig}`\n\n"
        + protocol.replace("\n", "  \n")
        + "\n\nCheck a new controller with `python -m workbench check-controller "
        "path/to/file.py:ClassName` before a long study.\n"
    )


def estimator_section() -> str:
    out = [
        "## Estimators\n",
        "The built-ins of the estimator registry (`controllers.estimator_registry`, which also "
        "finds installed plug-ins), by name: the `estimator` option of the laws, or "
        "`make_estimator(name, **options)`. Options are each estimator's `options_class`; a law "
        "that carries the estimator takes them in its `estimator_options` "
        "(`--controller-opt estimator.KEY=VALUE`).\n",
    ]
    for name, entry in estimator_entries().items():
        if entry.source != "built-in":  # the reference describes this code, not plug-ins
            continue
        cls = entry.load()
        schema = cls.options_class
        hints = typing.get_type_hints(schema)
        rows = [
            [f"`{f.name}`", type_name(hints.get(f.name, Any)), default_text(f)]
            for f in dataclasses.fields(schema)
        ]
        rows += [[f"`{o}`", kind, new] for o, kind, new in renamed_rows(schema)]
        text = entry.description or first_paragraph(cls)
        batch = "yes" if entry.batch_class is not None else "no (its laws run per seed)"
        fast = "yes" if entry.has_fast_path else "no"
        out.append(f"### `{name}`\n\n{text}\n\nBatch version: {batch}; fast path: {fast}.\n")
        out.append(table(["option", "type", "default"], rows) if rows else "No options.\n")
    return "\n".join(out)


def controller_section() -> str:
    out = [
        "## Controllers (built-in)\n",
        "Options as `--controller-opt key=value` (or `NAME.key=value` with several "
        "controllers; `estimator.key=value` for an option of the law's estimator, which goes "
        "into its `estimator_options`), `[controllers.NAME]` in a compare config, or keywords "
        "of `workbench.make_controller`. `python -m workbench list --verbose` prints the same.\n",
    ]
    for name, entry in builtin_entries().items():
        rows = [[f"`{o}`", kind.replace("|", "or"), d] for o, kind, d in describe(entry)]
        out.append(f"### `{name}`\n\n{first_paragraph(entry.target())}\n")
        out.append(f"Batch version: {batch_support(entry)}.\n")
        out.append(table(["option", "type", "default"], rows))
    return "\n".join(out)


def builtin_scenario_section() -> str:
    rows = []
    for name, sc in builtin_scenarios().items():
        case = str(sc.noise_case) if sc.noise_case else "custom"
        rows.append([f"`{name}`", f"{sc.T:g}", f"{sc.duration:g}", case, sc.digest()])
    return "## Built-in scenarios\n\n" + table(
        ["name", "T (s)", "duration (s)", "noise case", "digest"], rows
    )
