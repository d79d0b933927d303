"""What names a controller: a spec (name, options, label) and a registry entry (how to build it).

Both are small frozen dataclasses so a spec is part of a run's cache key and an entry can be
pickled to a worker process.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any


@dataclass(frozen=True)
class ControllerSpec:
    """Which controller, with which options, under which label in tables."""

    name: str
    options: dict[str, Any] = field(default_factory=dict)
    label: str = ""

    @property
    def display(self) -> str:
        return self.label or self.name

    def key(self) -> str:
        """Stable text of name + options (part of the run's cache key); a table of options
        (estimator_options) in sorted order, so the same options give the same key."""
        opts = ",".join(f"{k}={_canonical(self.options[k])}" for k in sorted(self.options))
        return f"{self.name}[{opts}]"


def _canonical(value: Any) -> str:
    """repr, with dict keys sorted (a flat value's repr is unchanged, so are its keys)."""
    if isinstance(value, dict):
        inner = ", ".join(f"{k!r}: {_canonical(value[k])}" for k in sorted(value, key=str))
        return "{" + inner + "}"
    return repr(value)


@dataclass(frozen=True)
class ControllerEntry:
    """One registered controller. `factory(**options)` returns a fresh, validated instance.

    `source` says where it came from (shown by `list`); `origin` is the text that registers it
    again (`path.py:Class` as given on the command line, the entry-point name, or the name).
    """

    name: str
    factory: Callable[..., Any]
    source: str  # "built-in (module)", "entry point ... (distribution ...)", or a file path
    origin: str = ""

    def target(self) -> Any:
        """The class (or factory) behind the entry; imports it if needed."""
        load = getattr(self.factory, "load", None)
        return load() if load is not None else self.factory
