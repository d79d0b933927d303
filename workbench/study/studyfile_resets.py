"""A study file's built-in controllers against its cells' scenarios: each is reset once per
distinct sampling time, run length and thrust limit of its cells, so an option that does not
fit a scenario (an MPC `ts` that is no multiple of a swept `T`) is one line when the file is
read, not a failure of every run."""

from __future__ import annotations

from typing import Any

import numpy as np

from controllers.base import ControllerError
from workbench.sim.context import control_context
from workbench.sim.registry import builtin_entries, make_controller
from workbench.study.studyfile_expand import to_study
from workbench.study.studyfile_model import StudyFile


def check_resets(study: StudyFile, entries: dict[str, Any], fail: Any) -> None:
    """Reset each built-in controller once per distinct `_context_key` of its cells: an
    option that does not fit a scenario (an MPC `ts` that is no multiple of the scenario's T)
    is a ControllerError in reset, and is one line here instead of every run failing. Other
    controllers are not run in this process (their reset is checked per run)."""
    builtin = builtin_entries()
    built: dict[str, Any] = {}
    seen: set[tuple[str, str]] = set()
    for cell in to_study(study).experiments[0].cells:
        name = cell.spec.name
        if name not in builtin or entries.get(name) != builtin[name]:
            continue
        key = cell.spec.key()
        if key not in built:
            try:
                built[key] = make_controller(cell.spec, entries)
            except Exception:  # noqa: BLE001 - reported per run, with the reason
                built[key] = None
        controller = built[key]
        if controller is None:
            continue
        ctx = control_context(cell.scenario, controller, np.random.default_rng(0))
        ident = (key, _context_key(ctx))
        if ident in seen:
            continue
        seen.add(ident)
        try:
            controller.reset(ctx)
        except ControllerError as exc:
            labels = dict(cell.labels)
            label, scenario = labels.pop("controller"), labels.pop("scenario")
            point = "".join(f", {k} = {v!r}" for k, v in labels.items() if k != "T")
            raise fail(
                f"[[controller]] {label!r} on [[scenario]] {scenario!r} (T = {ctx.T:g} s{point}): "
                f"{exc}"
            ) from None
        except Exception:  # noqa: BLE001 - any other failure is the runs' to report
            continue


def _context_key(ctx: Any) -> tuple[float, int, bytes]:
    """The part of a control context that a built-in's options are checked against in reset:
    the sampling time (an MPC's ts), the run length (its horizon) and the thrust limit. One
    reset per distinct key keeps a large grid's check short (an MPC reset builds its QP)."""
    return float(ctx.T), int(ctx.n_steps), np.asarray(ctx.tau_max, float).tobytes()
