"""Options and option values that were renamed: the old ones still work, with a warning.

An options class lists them in two class attributes (`ClassVar`s, so they are no fields):

    renamed_options: ClassVar[dict[str, str]] = {"old_name": "new_name"}
    renamed_values: ClassVar[dict[str, dict[Any, Any]]] = {"name": {"old": "new"}}

`make_options` replaces them before it checks anything, with a DeprecationWarning that names
the new spelling, so a study file, a compare config or a script written before the rename runs
unchanged (and gets the same numbers).
"""

from __future__ import annotations

import warnings
from typing import Any


def renamed_key(options_cls: type, key: str) -> str:
    """The current name of option `key` (itself unless it was renamed)."""
    return (getattr(options_cls, "renamed_options", None) or {}).get(key, key)


def current_options(options_cls: type, values: dict[str, Any], owner: str) -> dict[str, Any]:
    """`values` with renamed options and values replaced by their new spelling, each with a
    DeprecationWarning; an old and a new name given together keep the new one's value."""
    names = getattr(options_cls, "renamed_options", None) or {}
    choices = getattr(options_cls, "renamed_values", None) or {}
    if not names and not choices:
        return values
    out: dict[str, Any] = {}
    for key, value in values.items():
        new = names.get(key, key)
        if new != key:
            note = f"ignored: {new} is given too" if new in values else f"write {new}"
            _warn(f"{owner}: option {key} is deprecated ({note})")
            if new in values:
                continue
        old_values = choices.get(new, {})
        if _hashable(value) and value in old_values:
            _warn(
                f"{owner}: option {new}={value!r} is deprecated (write {new}={old_values[value]!r})"
            )
            value = old_values[value]
        out[new] = value
    return out


def _hashable(value: Any) -> bool:
    try:
        hash(value)
    except TypeError:
        return False
    return True


def _warn(text: str) -> None:
    # stacklevel: the caller of make_options (or of the options check that calls it)
    warnings.warn(text, DeprecationWarning, stacklevel=4)
