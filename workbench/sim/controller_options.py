"""The options a controller declares (an options dataclass, or its constructor's keyword
parameters) and how user values are checked against them."""

from __future__ import annotations

import dataclasses
import inspect
import typing
from dataclasses import field
from typing import Any

from controllers.base import ControllerError, make_options
from controllers.renamed import current_options
from workbench.errors import did_you_mean

_SIMPLE_TYPES = (bool, int, float, str)


def options_schema(target: Any) -> tuple[type | None, dict[str, Any]]:
    """(dataclass of declared options or None if any keyword is accepted, default overrides).

    `options_class` wins; otherwise the keyword parameters of `__init__` (or of a factory)
    become a dataclass whose field types are the annotations, or the types of the defaults.
    """
    declared = getattr(target, "options_class", None)
    if declared is not None and dataclasses.is_dataclass(declared):
        return declared, dict(getattr(target, "default_options", {}) or {})
    try:
        sig = inspect.signature(target)
    except (TypeError, ValueError):
        return None, {}
    func = target.__init__ if inspect.isclass(target) else target
    try:
        hints = typing.get_type_hints(func)
    except Exception:  # noqa: BLE001 - unresolvable annotations: fall back to the defaults
        hints = {}
    required: list[tuple[str, Any]] = []
    optional: list[tuple[str, Any, Any]] = []
    for p in sig.parameters.values():
        if p.kind is p.VAR_KEYWORD:
            return None, {}
        if p.kind in (p.VAR_POSITIONAL, p.POSITIONAL_ONLY):
            continue
        hint = hints.get(p.name, inspect.Parameter.empty)
        if hint is inspect.Parameter.empty:
            default_type = type(p.default)
            hint = default_type if default_type in _SIMPLE_TYPES else Any
        if p.default is p.empty:
            required.append((p.name, hint))
        else:
            optional.append((p.name, hint, field(default=p.default)))
    name = f"{getattr(target, '__name__', 'Controller')}Options"
    return dataclasses.make_dataclass(name, [*required, *optional], frozen=True), {}


def validate_options(target: Any, options: dict[str, Any], owner: str) -> dict[str, Any]:
    """The user's options converted to the declared types; ControllerError names the problem."""
    schema, defaults = options_schema(target)
    if schema is None:  # **kwargs: the controller validates (built-ins use make_options)
        return dict(options)
    # deprecated flat names of estimator options: the controller's estimator checks them
    aliases = {k: v for k, v in options.items() if k in estimator_aliases(schema)}
    options = {k: v for k, v in options.items() if k not in aliases}
    options = current_options(schema, options, owner)  # renamed options: new names, warned
    names = sorted(f.name for f in dataclasses.fields(schema))
    unknown = sorted(set(options) - set(names))
    if unknown:
        raise ControllerError(
            f"{owner}: unknown option {unknown[0]!r}; allowed: {', '.join(names) or 'none'}"
            + did_you_mean(unknown[0], names)
        )
    missing = [
        f.name
        for f in dataclasses.fields(schema)
        if f.default is dataclasses.MISSING
        and f.default_factory is dataclasses.MISSING
        and f.name not in options
        and f.name not in defaults
    ]
    if missing:
        raise ControllerError(f"{owner}: option {missing[0]!r} is required (it has no default)")
    opts = make_options(schema, {**defaults, **options}, owner)
    return {**{key: getattr(opts, key) for key in options}, **aliases}


def estimator_aliases(schema: type | None) -> tuple[str, ...]:
    """The deprecated flat names a law's options class still takes for its estimator's options
    (`estimator_aliases`, controllers.estimator_registry)."""
    return tuple(getattr(schema, "estimator_aliases", ()) or ())


def carries_estimator(schema: type | None) -> bool:
    """The options declare an estimator and its own options (`estimator`, `estimator_options`)."""
    if schema is None or not dataclasses.is_dataclass(schema):
        return False
    names = {f.name for f in dataclasses.fields(schema)}
    return {"estimator", "estimator_options"} <= names


def type_name(hint: Any) -> str:
    if typing.get_origin(hint) is typing.Literal:
        return " | ".join(repr(c) for c in typing.get_args(hint))
    return getattr(hint, "__name__", None) or str(hint).replace("typing.", "")
