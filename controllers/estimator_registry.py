"""Velocity estimators by name, in one place: built-ins and installed plug-ins, for every law.

A law that carries an estimator declares `estimator: str` in its options, checks it with
`check_estimator` in the options' `validate`, and builds it with `estimator_for`, which hands
the estimator those of the law's options its own options class declares (so the law's existing
`n_ensemble`, `forecast`, ... keep their names and defaults, and the estimator validates them).

Protocol: an estimator is a class with
  - `name: str` (its registry name), `description: str` (one line, for listings);
  - `options_class`: a frozen dataclass of its options, defaults included, optionally with
    `validate(owner)`; `make_estimator` converts and checks the user's values against it
    (`controllers.base.make_options`) and calls the class with them as keywords;
  - `reset(ctx: ControlContext)` at the start of every run (random draws from `ctx.rng` only);
  - `update(z, prediction, oracle_v_prev=None) -> v_hat` on numpy (3,) arrays, once per step;
optionally
  - `update_floats(z, prediction, oracle_v_prev=None) -> list[float]`: the same on lists of
    floats, for the laws' fast paths (without it, `float_update` wraps `update`);
  - `needs_oracle` / `needs_nominal_model: bool`, which the law forwards to the runner;
  - `observe_command(tau)`, called by the law with the command it issued after each step.

Sources: `BUILTINS` (imported when first used), and installed distributions that declare the
entry-point group `auv_workbench.estimators`, e.g. in their pyproject.toml
    [project.entry-points."auv_workbench.estimators"]
    my_filter = "my_package.filters:MyFilter"
The entry point's name is the estimator's name; it is imported only when used, and may not
reuse a built-in's name. Adding a built-in estimator: one module with its class, one line in
`BUILTINS`.
"""

from __future__ import annotations

import importlib
import importlib.metadata
from collections.abc import Callable
from dataclasses import dataclass, fields
from typing import Any

import numpy as np

from controllers.base import ControllerError, make_options

ENTRY_POINT_GROUP = "auv_workbench.estimators"

# name -> (module, class)
BUILTINS: dict[str, tuple[str, str]] = {
    "raw": ("controllers.estimators", "RawEstimator"),
    "enkf": ("controllers.estimators", "EnKFEstimator"),
    "kf": ("controllers.estimators", "KalmanEstimator"),
    "enkf_classic": ("controllers.classic_enkf", "ClassicEnKFEstimator"),
}

_REQUIRED = ("options_class", "reset", "update")


@dataclass(frozen=True)
class EstimatorEntry:
    """One registered estimator: where it comes from and how to import its class."""

    name: str
    target: str  # "module:Class"
    source: str  # "built-in" or the entry point and its distribution

    def load(self) -> type:
        """Import the class and check it has what the protocol asks (a ControllerError if not)."""
        module_name, _, attr = self.target.partition(":")
        try:
            cls = getattr(importlib.import_module(module_name), attr)
        except Exception as exc:  # noqa: BLE001 - a broken plug-in is a clear user error
            raise ControllerError(
                f"estimator {self.name} ({self.source}): cannot load {self.target}: "
                f"{type(exc).__name__}: {exc}"
            ) from None
        missing = [m for m in _REQUIRED if not hasattr(cls, m)]
        if missing:
            raise ControllerError(
                f"estimator {self.name} ({self.source}): {self.target} lacks {', '.join(missing)}"
            )
        if getattr(cls, "name", None) != self.name:
            raise ControllerError(
                f"estimator {self.name} ({self.source}): its class says name="
                f"{getattr(cls, 'name', None)!r}"
            )
        return cls

    @property
    def options_class(self) -> type:
        return self.load().options_class

    @property
    def description(self) -> str:
        return str(getattr(self.load(), "description", ""))


def estimator_entries() -> dict[str, EstimatorEntry]:
    """Every estimator: built-ins, then installed plug-ins (not imported; a clash is an error)."""
    out = {
        name: EstimatorEntry(name, f"{module}:{cls}", "built-in")
        for name, (module, cls) in BUILTINS.items()
    }
    for ep in importlib.metadata.entry_points(group=ENTRY_POINT_GROUP):
        dist = getattr(ep, "dist", None)
        dist_text = f"{dist.name} {dist.version}" if dist is not None else "unknown distribution"
        source = f"entry point {ep.name} = {ep.value} (distribution {dist_text})"
        if ep.name in out:
            raise ControllerError(
                f"estimator {ep.name!r} is defined twice: by {out[ep.name].source} and by {source}"
            )
        out[ep.name] = EstimatorEntry(ep.name, ep.value, source)
    return out


def estimator_names() -> tuple[str, ...]:
    """The names an `estimator` option accepts."""
    return tuple(estimator_entries())


def find_estimator(name: str) -> EstimatorEntry:
    """The entry of a registered name (a built-in is found without looking at plug-ins)."""
    if name in BUILTINS:
        module, cls = BUILTINS[name]
        return EstimatorEntry(name, f"{module}:{cls}", "built-in")
    entries = estimator_entries()
    if name not in entries:
        raise ControllerError(f"estimator={name!r} not allowed; choose one of {', '.join(entries)}")
    return entries[name]


def check_estimator(value: str, owner: str, field: str = "estimator") -> None:
    """Raise a ControllerError naming the option, its value and every registered name."""
    if value in BUILTINS:
        return
    names = estimator_names()
    if value not in names:
        raise ControllerError(
            f"{owner}: option {field}={value!r} not allowed; choose one of {', '.join(names)}"
        )


def make_estimator(name: str, **options: Any) -> Any:
    """A fresh estimator, its options converted and checked against its options class."""
    return _build(find_estimator(name).load(), name, options)


def estimator_for(options: Any, forwarded: tuple[str, ...], owner: str) -> Any:
    """The estimator a law's options ask for (`options.estimator`, checked by the options'
    `validate`), given the law's options named in `forwarded` that the estimator's options
    class also declares."""
    name = options.estimator
    try:
        cls = find_estimator(name).load()
        declared = {f.name for f in fields(cls.options_class)}
        return _build(cls, name, {k: getattr(options, k) for k in forwarded if k in declared})
    except ControllerError as exc:
        raise ControllerError(f"{owner}: {exc}") from None


def _build(cls: type, name: str, options: dict[str, Any]) -> Any:
    opts = make_options(cls.options_class, options, f"estimator {name}")
    return cls(**{f.name: getattr(opts, f.name) for f in fields(opts)})


def float_update(estimator: Any) -> Callable[..., list[float]]:
    """The estimator's plain-float update, or its numpy `update` wrapped to look like one."""
    fast = getattr(estimator, "update_floats", None)
    if fast is not None:
        return fast

    def update_floats(z: list[float], prediction: list[float], oracle_v_prev=None) -> list:
        v = estimator.update(np.array(z, float), np.array(prediction, float), oracle_v_prev)
        return np.asarray(v, float).tolist()

    return update_floats
