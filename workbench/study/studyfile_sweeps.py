"""The [[sweep]] entries of a study file: every value of every sweep is built once (its
scenario, or its controller with the swept option) so a bad value is one line before any run."""

from __future__ import annotations

from workbench.sim.registry import ControllerSpec
from workbench.study.studyfile_controllers import check_controller
from workbench.study.studyfile_model import SWEEP_KEYS
from workbench.study.studyfile_scenarios import build_scenario
from workbench.study.sweeps import (
    Sweep,
    check_scenario_field,
    same_value_key,
    with_field,
    with_option,
)


def read_sweeps(value, scenarios, controllers, entries, steady, fail) -> list[Sweep]:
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
            if label not in labels or not option:
                raise fail(
                    f"{where}: unknown controller label {label!r}; labels: {', '.join(labels)}"
                )
            c = labels[label]
            for v in values:
                spec = ControllerSpec(c.spec.name, with_option(c.spec.options, option, v), label)
                check_controller(spec, entries, f"{where} value {v!r}", fail)
        else:
            check_scenario_field(name, where, fail)
            for sc in scenarios:
                for v in values:
                    data = with_field(sc.data, sc.scenario, name, v)
                    build_scenario(
                        data,
                        sc.default_name,
                        steady,
                        lambda e, v=v, s=sc, w=where: fail(f"{w} value {v!r} ({s.label!r}) {e}"),
                    )
        out.append(sweep)
    return out
