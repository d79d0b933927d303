"""Options as the command line gives them (`--controller-opt key=value`, `estimator.key=value`)
turned into values of each option's declared type, and one set of options laid over another."""

from __future__ import annotations

import dataclasses
import typing
from typing import Any

from controllers.base import ControllerError, convert_text
from controllers.estimator_registry import NAMESPACE, find_estimator
from controllers.renamed import renamed_key
from workbench.errors import did_you_mean
from workbench.sim.controller_options import carries_estimator, estimator_aliases, options_schema
from workbench.sim.controller_spec import ControllerEntry

# `--controller-opt estimator.KEY=VALUE`: an option of the controller's estimator
ESTIMATOR_PREFIX = "estimator."


def merge_options(base: dict[str, Any], over: dict[str, Any]) -> dict[str, Any]:
    """`over` on top of `base`, estimator_options merged key by key (a config's estimator
    options and an experiment's own both count; the later one wins per key)."""
    out = {**base, **over}
    inner_base, inner_over = base.get(NAMESPACE), over.get(NAMESPACE)
    if isinstance(inner_base, dict) and isinstance(inner_over, dict):
        out[NAMESPACE] = {**inner_base, **inner_over}
    return out


def options_from_text(
    entry: ControllerEntry, texts: dict[str, str], base: dict[str, Any] | None = None
) -> dict[str, Any]:
    """`--controller-opt key=value` strings as values of each option's declared type;
    `estimator.key=value` is an option of the controller's estimator (into estimator_options),
    converted by the estimator's own options class.

    The command line is the only place where text becomes numbers: files (TOML) must give
    values of the field's type. A controller without declared options gets the strings.
    `base`: options the texts go on top of (a compare config's), which may name the estimator."""
    own = {k: t for k, t in texts.items() if not k.startswith(ESTIMATOR_PREFIX)}
    nested = {k[len(ESTIMATOR_PREFIX) :]: t for k, t in texts.items() if k not in own}
    schema, defaults = options_schema(entry.target())
    if schema is None:
        return {**own, **({NAMESPACE: nested} if nested else {})}
    hints = typing.get_type_hints(schema)
    owner = f"controller {entry.name}"
    aliases = estimator_aliases(schema)
    out: dict[str, Any] = {}
    for key, text in own.items():
        if key in aliases:
            continue  # converted below, by the estimator's options class
        hint = hints.get(renamed_key(schema, key))  # an old name: renamed when built
        if hint is None:
            allowed = ", ".join(sorted(f.name for f in dataclasses.fields(schema))) or "none"
            raise ControllerError(
                f"{owner}: unknown option {key!r}; allowed: {allowed}" + did_you_mean(key, hints)
            )
        out[key] = _from_text(owner, key, hint, text)
    flat = {k: t for k, t in own.items() if k in aliases}
    if not nested and not flat:
        return out
    if not carries_estimator(schema):
        raise ControllerError(
            f"{owner}: option {ESTIMATOR_PREFIX}{next(iter(nested))}: this controller carries "
            f"no estimator (it declares no {NAMESPACE} option)"
        )
    given = {**defaults, **(base or {}), **out}
    name = given.get("estimator", _field_default(schema, "estimator"))
    try:
        est_class = find_estimator(name).options_class
    except ControllerError as exc:
        raise ControllerError(f"{owner}: {exc}") from None
    est_hints = typing.get_type_hints(est_class)
    where = f"{owner}: estimator {name}"

    def value(shown: str, key: str, text: str) -> Any:
        hint = est_hints.get(renamed_key(est_class, key))  # an old name: renamed when built
        return text if hint is None else _from_text(where, shown, hint, text)

    if nested:  # an unknown key stays text: the estimator's check names it
        out[NAMESPACE] = {k: value(f"{NAMESPACE}.{k}", k, t) for k, t in nested.items()}
    for key, text in flat.items():  # deprecated; dropped later if the estimator lacks it
        out[key] = value(key, key, text)
    return out


def _from_text(owner: str, shown: str, hint: Any, text: str) -> Any:
    args = [a for a in typing.get_args(hint) if a is not type(None)]
    if len(args) == 1 and len(typing.get_args(hint)) == 2:  # Optional[X]
        if text.lower() == "none":
            return None
        hint = args[0]
    try:
        return convert_text(hint, text)
    except ValueError:
        kind = getattr(hint, "__name__", str(hint))
        raise ControllerError(f"{owner}: option {shown}={text!r} is not a valid {kind}") from None


def _field_default(schema: type, name: str) -> Any:
    for f in dataclasses.fields(schema):
        if f.name == name:
            return f.default
    return None
