"""Finds controllers by name: the built-ins (more sources are added by the drop-in issue).

A controller *spec* is a name plus options; `make_controller(spec)` builds a fresh instance
(every run gets its own, so no state leaks between runs or processes).
"""

from __future__ import annotations

import importlib
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

from controllers.base import ControllerError

# name -> (module, class): imported lazily so a missing optional solver only hurts its user
BUILTINS: dict[str, tuple[str, str]] = {
    "linear": ("controllers.linear", "LinearController"),
    "tdc": ("controllers.tdc", "TDCController"),
    "enkf_tde": ("controllers.enkf_tde", "EnKFTDEController"),
    "kf_tde": ("controllers.enkf_tde", "KFTDEController"),
    "mpc": ("controllers.mpc", "MPCController"),
}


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
        """Stable text of name + options (part of the run's cache key)."""
        opts = ",".join(f"{k}={self.options[k]!r}" for k in sorted(self.options))
        return f"{self.name}[{opts}]"


@dataclass(frozen=True)
class ControllerEntry:
    name: str
    factory: Callable[..., Any]
    source: str  # "built-in", "entry point <dist>", or a file path


def builtin_entries() -> dict[str, ControllerEntry]:
    out: dict[str, ControllerEntry] = {}
    for name, (module, cls) in BUILTINS.items():
        out[name] = ControllerEntry(name, _lazy(module, cls), f"built-in ({module})")
    return out


def _lazy(module: str, cls: str) -> Callable[..., Any]:
    def factory(**options: Any) -> Any:
        try:
            mod = importlib.import_module(module)
        except ImportError as exc:
            raise ControllerError(f"controller module {module} cannot be imported: {exc}") from None
        return getattr(mod, cls)(**options)

    factory.__qualname__ = f"{module}.{cls}"
    return factory


def make_controller(spec: ControllerSpec, entries: dict[str, ControllerEntry] | None = None) -> Any:
    """A fresh controller instance for one run; unknown names are a ControllerError."""
    entries = builtin_entries() if entries is None else entries
    if spec.name not in entries:
        raise ControllerError(
            f"controller={spec.name!r}: unknown; available: {', '.join(sorted(entries))}"
        )
    try:
        return entries[spec.name].factory(**spec.options)
    except ControllerError:
        raise
    except TypeError as exc:
        raise ControllerError(f"controller {spec.name}: bad options ({exc})") from None


def controller_entries(extra: list[str] | None = None) -> dict[str, ControllerEntry]:
    """Built-ins plus controllers named on the command line (`path/to/file.py:ClassName`)."""
    entries = builtin_entries()
    for text in extra or []:
        if ":" in text and text.split(":", 1)[0].endswith(".py"):
            entry = load_file_entry(text)
            if entry.name in entries:
                raise ControllerError(
                    f"controller name {entry.name!r} from {entry.source} clashes with "
                    f"{entries[entry.name].source}"
                )
            entries[entry.name] = entry
    return entries


def load_file_entry(text: str) -> ControllerEntry:
    """Import `file.py:ClassName` (this executes the file) and register its class."""
    import importlib.util
    from pathlib import Path

    path_text, _, cls_name = text.rpartition(":")
    path = Path(path_text)
    if not path.is_file():
        raise ControllerError(f"--controller {text!r}: file {path_text!r} not found")
    mod_name = f"auv_user_controller_{abs(hash(str(path.resolve())))}"
    spec = importlib.util.spec_from_file_location(mod_name, path)
    module = importlib.util.module_from_spec(spec)
    try:
        spec.loader.exec_module(module)
    except Exception as exc:  # noqa: BLE001 - the user's file, reported in one line
        raise ControllerError(f"{path_text}: import failed: {type(exc).__name__}: {exc}") from None
    cls = getattr(module, cls_name, None)
    if cls is None:
        raise ControllerError(f"{path_text}: no class {cls_name!r}")
    for member in ("reset", "step"):
        if not callable(getattr(cls, member, None)):
            raise ControllerError(
                f"{path_text}:{cls_name}: missing method {member}() of Controller"
            )
    name = getattr(cls, "name", None)
    if not isinstance(name, str) or not name:
        raise ControllerError(f"{path_text}:{cls_name}: needs a class attribute name = '...'")
    return ControllerEntry(name, cls, str(path))
