"""Every controller spec of a study built once, before any run: bad options are user errors
(exit 2); an MPC backend that cannot be built marks its cells unavailable; a drop-in whose
constructor crashes is left to fail its runs (reported)."""

from __future__ import annotations

import dataclasses
from typing import Any

from controllers.base import ControllerError
from workbench.sim.declarations import options_of
from workbench.sim.registry import ControllerSpec, make_controller
from workbench.study.experiments import Experiment, Plan


def _constructs(name: str, entries: dict[str, Any]) -> bool:
    try:
        make_controller(ControllerSpec(name, {}), entries)
    except Exception:  # noqa: BLE001
        return False
    return True


def check_specs(
    experiments: list[Experiment], entries: dict[str, Any], plan: Plan
) -> tuple[list[Experiment], dict[str, dict[str, Any]]]:
    """Build every spec once: bad options are user errors (exit 2) before any run; an MPC
    backend that cannot be built marks its cells unavailable; a drop-in whose constructor
    crashes is left to fail its runs (reported). Returns the options in force per spec key."""
    in_force: dict[str, dict[str, Any]] = {}
    broken: dict[str, str] = {}
    default_mpc = ControllerSpec("mpc", dict(plan.options.get("mpc", {})))
    for exp in experiments:
        for cell in exp.cells:
            key = cell.spec.key()
            if cell.unavailable or key in in_force or key in broken:
                continue
            try:
                ctrl = make_controller(cell.spec, entries)
            except ControllerError as exc:
                alt_backend = cell.spec.name == "mpc" and key != default_mpc.key()
                if alt_backend and entries["mpc"].source.startswith("built-in"):
                    broken[key] = str(exc)
                    continue
                if cell.spec.options and _constructs(cell.spec.name, entries):
                    raise  # it builds without these options: they are wrong (exit 2)
                in_force[key] = {"error": str(exc)}  # a broken constructor: its runs fail
                continue
            except Exception as exc:  # noqa: BLE001 - a broken drop-in: its runs will fail
                in_force[key] = {"error": f"{type(exc).__name__}: {exc}"}
                continue
            in_force[key] = options_of(ctrl)
    if broken:
        experiments = [
            dataclasses.replace(
                e,
                cells=tuple(
                    dataclasses.replace(c, unavailable=broken[c.spec.key()])
                    if c.spec.key() in broken
                    else c
                    for c in e.cells
                ),
            )
            for e in experiments
        ]
    return experiments, in_force
