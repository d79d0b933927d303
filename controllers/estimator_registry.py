"""Velocity estimators by name, in one place: built-ins and installed plug-ins, for every law.

Protocol: an estimator is a class with
  - `name: str` (its registry name), `description: str` (one line, for listings);
  - `options_class`: a frozen dataclass of its options, defaults included, optionally with
    `validate(owner)`; the registry converts and checks the user's values against it
    (`controllers.base.make_options`) and calls the class with them as keywords;
  - `reset(ctx: ControlContext)` at the start of every run (random draws from `ctx.rng` only);
  - `update(z, prediction, oracle_v_prev=None) -> v_hat` on numpy (3,) arrays, once per step;
optionally
  - `update_floats(z, prediction, oracle_v_prev=None) -> list[float]`: its fast path, the same
    on lists of floats, for the laws' plain-float steps (without it, `float_update` wraps
    `update`);
  - `gain_row() -> (rows, i) | None`: for a law that applies the update itself, compiled (the
    TDC law, controllers.tdc_kernel), this step's row i of `rows` (mean_q, mean_r, K
    row-major: v_hat = f + K (z + mean_r - f), f = prediction + mean_q; i = -1: v_hat = 0),
    drawn as `update_floats` draws, or None when the step is not that case (then
    `update_floats` runs it);
  - `batch_class`: its batch version, built as `batch_class(options)` from the validated
    options (kept as `self.options`), with `reset(ctxs)` (one context per seed) and
    `update(z, prediction, oracle_v_prev)` on (B, 3) arrays, and `observe_command(tau)` if the
    estimator has it; seed b's numbers must be the per-seed estimator's. Without it, a law
    carrying the estimator runs per seed and says so (`batch_unsupported`); an instance can
    decline with `batchable = False`;
  - `needs_oracle` / `needs_nominal_model: bool`, which the law forwards to the runner;
  - `observe_command(tau)`, called by the law with the command it issued after each step.
A subclass keeps its parent's fast path and batch version only where it overrides none of the
members they stand for (`update` for the fast path; `options_class`, `__init__`, `reset`,
`update`, `update_floats`, `observe_command` for the batch version and for `gain_row`): a
variant is never batched, nor compiled, with its parent's arithmetic.

A law that carries an estimator declares `estimator: str` and `estimator_options: dict` in its
options class, checks the name with `check_estimator` in its `validate`, and builds both with
`with_estimator(options_class, values, owner)`: the estimator's options live in their own
namespace (`estimator_options = {q_scale = 0.1}`; `--controller-opt estimator.q_scale=0.1`),
checked by the estimator's own options class, so no law copies an estimator's option. A law may
keep old flat names as deprecated aliases (`estimator_aliases` on its options class: handed to
the estimator if it declares them, with a DeprecationWarning; a name in estimator_options wins).

Sources: `BUILTINS` (imported when first used), and installed distributions that declare the
entry-point group `auv_workbench.estimators`, e.g. in their pyproject.toml
    [project.entry-points."auv_workbench.estimators"]
    my_filter = "my_package.filters:MyFilter"
The entry point's name is the estimator's name; it is imported only when used, and may not
reuse a built-in's name. Adding a built-in estimator: one module with its class (and, if it
has one, its batch version), one line in `BUILTINS`; nothing in any law.
"""

from __future__ import annotations

import dataclasses
import importlib
import importlib.metadata
import typing
import warnings
from collections.abc import Callable, Mapping
from dataclasses import dataclass, fields
from typing import Any

import numpy as np

from controllers.base import ControllerError, make_options
from controllers.renamed import current_options

ENTRY_POINT_GROUP = "auv_workbench.estimators"
NAMESPACE = "estimator_options"  # the law option that holds the estimator's own options

# name -> (module, class)
BUILTINS: dict[str, tuple[str, str]] = {
    "raw": ("controllers.estimators", "RawEstimator"),
    "enkf": ("controllers.estimators", "EnKFEstimator"),
    "kf": ("controllers.kalman", "KalmanEstimator"),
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

    @property
    def batch_class(self) -> type | None:
        """Its batch version, or None (a law carrying it then runs per seed)."""
        return batch_class_of(self.load())

    @property
    def has_fast_path(self) -> bool:
        """True if it has its own plain-float `update_floats` (else `update` is wrapped)."""
        return _fast_path_of(self.load())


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
    cls = find_estimator(name).load()
    opts = make_options(cls.options_class, options, f"estimator {name}")
    return cls(**_values(opts))


def with_estimator(
    options_class: type, values: Mapping[str, Any], owner: str, lend: tuple[str, ...] = ()
) -> tuple[Any, Any]:
    """A law's validated options and the estimator they ask for.

    `values` are the law's options; `options.estimator` names the estimator and
    `options.estimator_options` holds its own options, checked by its options class. The
    options returned carry the estimator's options in force (defaults included), so a trace
    records them. Flat names in `options_class.estimator_aliases` are deprecated aliases (see
    the module docstring). `lend`: law options whose value is also the default of the
    estimator's option of that name, where it declares one that accepts it (the TDC's
    `implementation="reference"` runs the EnKF's reference implementation too)."""
    aliases = set(getattr(options_class, "estimator_aliases", ()))
    given = dict(values)
    flat = {k: given.pop(k) for k in list(given) if k in aliases}
    opts = make_options(options_class, given, owner)
    lent = {k: getattr(opts, k) for k in lend}
    estimator, in_force = build_estimator(
        opts.estimator, getattr(opts, NAMESPACE), owner, flat=flat, lent=lent
    )
    return dataclasses.replace(opts, **{NAMESPACE: in_force}), estimator


def build_estimator(
    name: str,
    given: Any,
    owner: str,
    flat: Mapping[str, Any] | None = None,
    lent: Mapping[str, Any] | None = None,
) -> tuple[Any, dict[str, Any]]:
    """The estimator `name` built from a law's `estimator_options` (`given`), and its options
    in force; errors name `estimator_options.<key>`, the value and what is allowed."""
    if not isinstance(given, Mapping) or not all(isinstance(k, str) for k in given):
        raise ControllerError(
            f"{owner}: option {NAMESPACE}={given!r} is not a table of the estimator's options "
            f"(e.g. {NAMESPACE} = {{ n_ensemble = 50 }})"
        )
    try:
        cls = find_estimator(name).load()
    except ControllerError as exc:
        raise ControllerError(f"{owner}: {exc}") from None
    where = f"{owner}: estimator {name}"
    given = current_options(cls.options_class, dict(given), where)  # renamed: with a warning
    declared = {f.name for f in fields(cls.options_class)}
    unknown = sorted(set(given) - declared)
    if unknown:
        raise ControllerError(
            f"{where}: unknown option '{NAMESPACE}.{unknown[0]}'; allowed: "
            f"{', '.join(sorted(declared)) or 'none'}" + _declared_by_others(unknown[0], name)
        )
    values = dict(given)
    for key, value in (flat or {}).items():
        if key in values:
            note = f"ignored: {NAMESPACE}.{key} is given too"
        elif key in declared:
            values[key], note = value, f"write {NAMESPACE}.{key}"
        else:
            note = f"ignored: estimator {name} has no option {key}"
        warnings.warn(
            f"{owner}: option {key} is deprecated ({note})", DeprecationWarning, stacklevel=4
        )
    hints = typing.get_type_hints(cls.options_class)
    for key, value in (lent or {}).items():
        if key in declared and key not in values and _accepts(hints.get(key, Any), value):
            values[key] = value
    try:
        opts = make_options(cls.options_class, values, where)
    except ControllerError as exc:
        message = str(exc)
        for key in given:
            old = f"{where}: option {key}="
            if message.startswith(old):
                message = f"{where}: option {NAMESPACE}.{key}=" + message[len(old) :]
        raise ControllerError(message) from None
    in_force = _values(opts)
    return cls(**in_force), in_force


def estimator_for(options: Any, forwarded: tuple[str, ...], owner: str) -> Any:
    """Deprecated (use `with_estimator`): the estimator `options.estimator` names, given
    `options.estimator_options` if the law declares it and, as before, the law's own options
    named in `forwarded` that the estimator's options class declares."""
    if forwarded:
        warnings.warn(
            f"{owner}: estimator_for(options, forwarded, owner) is deprecated; declare "
            f"{NAMESPACE} and use with_estimator",
            DeprecationWarning,
            stacklevel=2,
        )
    flat = {k: getattr(options, k) for k in forwarded if hasattr(options, k)}
    given = getattr(options, NAMESPACE, {}) or {}
    try:
        declared = {f.name for f in fields(find_estimator(options.estimator).options_class)}
    except ControllerError as exc:
        raise ControllerError(f"{owner}: {exc}") from None
    given = {**{k: v for k, v in flat.items() if k in declared}, **given}
    return build_estimator(options.estimator, given, owner)[0]


def _values(opts: Any) -> dict[str, Any]:
    return {f.name: getattr(opts, f.name) for f in fields(opts)}


def _accepts(hint: Any, value: Any) -> bool:
    """A lent value goes only to an option whose declared type takes it."""
    if typing.get_origin(hint) is typing.Literal:
        return value in typing.get_args(hint)
    if hint in (bool, int, float, str):
        return isinstance(value, hint)
    return True


def _declared_by_others(key: str, name: str) -> str:
    """' (q_scale is an option of estimator enkf_classic)' when other estimators declare it."""
    try:
        entries = estimator_entries()
    except ControllerError:
        entries = {n: find_estimator(n) for n in BUILTINS}
    others = []
    for other, entry in entries.items():
        if other == name:
            continue
        try:
            if key in {f.name for f in fields(entry.options_class)}:
                others.append(other)
        except ControllerError:
            continue  # a broken plug-in is reported where it is used
    return f" ({key} is an option of estimator {', '.join(others)})" if others else ""


# --- what an estimator class offers: its fast path, its batch version ---------------------------

_BATCH_MEMBERS = (
    "options_class",
    "__init__",
    "reset",
    "update",
    "update_floats",
    "observe_command",
)


def _owner(cls: type, member: str) -> int | None:
    """Index in the MRO of the class that defines `member`, or None."""
    for i, klass in enumerate(cls.__mro__):
        if member in vars(klass):
            return i
    return None


def _fast_path_of(cls: type) -> bool:
    fast, update = _owner(cls, "update_floats"), _owner(cls, "update")
    return fast is not None and (update is None or fast <= update)


def batch_class_of(cls: type) -> type | None:
    """The batch version `cls` declares, unless a subclass overrode what it stands for."""
    owner = _owner(cls, "batch_class")
    if owner is None or getattr(cls, "batch_class", None) is None:
        return None
    for member in _BATCH_MEMBERS:
        at = _owner(cls, member)
        if at is not None and at < owner:
            return None
    return cls.batch_class


def batch_version(estimator: Any) -> Any | None:
    """A fresh batch version of this estimator (built from its options), or None."""
    if estimator is None:
        return None
    cls = batch_class_of(type(estimator))
    if cls is None or not getattr(estimator, "batchable", True):
        return None
    return cls(estimator.options)


def gain_row_of(estimator: Any) -> Callable[[], Any] | None:
    """The estimator's `gain_row`, unless a subclass overrode what it stands for (the members of
    the batch version: its update, options, construction and reset), or None."""
    cls = type(estimator)
    owner = _owner(cls, "gain_row")
    if owner is None or any(
        at is not None and at < owner for at in (_owner(cls, m) for m in _BATCH_MEMBERS)
    ):
        return None
    return estimator.gain_row


def float_update(estimator: Any) -> Callable[..., list[float]]:
    """The estimator's plain-float update, or its numpy `update` wrapped to look like one."""
    if _fast_path_of(type(estimator)):
        return estimator.update_floats

    def update_floats(z: list[float], prediction: list[float], oracle_v_prev=None) -> list:
        v = estimator.update(np.array(z, float), np.array(prediction, float), oracle_v_prev)
        return np.asarray(v, float).tolist()

    return update_floats
