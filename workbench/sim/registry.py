"""Finds controllers by name: built-ins, installed plug-ins and files named on the command line.

Sources, in the order they are merged (a name defined twice is a ControllerError naming both):
  - built-ins (`BUILTINS`), imported only when used so a missing optional solver hurts its user;
  - installed distributions declaring the entry-point group `auv_workbench.controllers`
    (`name = "package.module:ClassOrFactory"`), imported only when used;
  - `path/to/file.py:ClassName` given with `--controller` (repeatable).
    Loading a file *executes* it, exactly like `import`.

A controller *spec* is a name plus options; `make_controller(spec)` builds a fresh instance
(every run gets its own, so no state leaks between runs or processes). How an entry is loaded
and built (options validated first, every failure one line) is in controller_loading.py; the
options as text in controller_option_text.py; what `list` shows in controller_listing.py. Their
names are importable from here too.
"""

from __future__ import annotations

import importlib.metadata
from pathlib import Path
from typing import Any

from controllers.base import ControllerError
from workbench.errors import did_you_mean
from workbench.sim.controller_listing import batch_support, describe, describe_estimator
from workbench.sim.controller_loading import (
    NAME_PATTERN,
    ConstructionError,
    FileFactory,
    ImportFactory,
    build,
    check_interface,
    load_file_class,
    load_file_module,
)
from workbench.sim.controller_option_text import ESTIMATOR_PREFIX, merge_options, options_from_text
from workbench.sim.controller_spec import ControllerEntry, ControllerSpec

__all__ = [
    "BUILTINS",
    "ENTRY_POINT_GROUP",
    "ESTIMATOR_PREFIX",
    "NAME_PATTERN",
    "ConstructionError",
    "ControllerEntry",
    "ControllerSpec",
    "FileFactory",
    "ImportFactory",
    "batch_support",
    "build",
    "builtin_entries",
    "check_interface",
    "controller_entries",
    "describe",
    "describe_estimator",
    "entry_name",
    "entry_point_entries",
    "load_file_class",
    "load_file_entry",
    "load_file_module",
    "make_controller",
    "merge_options",
    "option_error",
    "options_from_text",
]

ENTRY_POINT_GROUP = "auv_workbench.controllers"

# name -> (module, class): imported lazily so a missing optional solver only hurts its user
BUILTINS: dict[str, tuple[str, str]] = {
    "linear": ("controllers.linear", "LinearController"),
    "tdc": ("controllers.tdc", "TDCController"),
    "enkf_tde": ("controllers.enkf_tde", "EnKFTDEController"),
    "kf_tde": ("controllers.enkf_tde", "KFTDEController"),
    "mpc": ("controllers.mpc", "MPCController"),
}

# --- discovery ------------------------------------------------------------------------------------


def builtin_entries() -> dict[str, ControllerEntry]:
    out: dict[str, ControllerEntry] = {}
    for name, (module, cls) in BUILTINS.items():
        factory = ImportFactory(name, module, cls, f"built-in {module}", strict_name=False)
        out[name] = ControllerEntry(name, factory, f"built-in ({module})", name)
    return out


def entry_point_entries() -> dict[str, ControllerEntry]:
    """Controllers of installed distributions (group `auv_workbench.controllers`), not imported."""
    out: dict[str, ControllerEntry] = {}
    for ep in importlib.metadata.entry_points(group=ENTRY_POINT_GROUP):
        dist = getattr(ep, "dist", None)
        dist_text = f"{dist.name} {dist.version}" if dist is not None else "unknown distribution"
        source = f"entry point {ep.name} = {ep.value} (distribution {dist_text})"
        if not NAME_PATTERN.fullmatch(ep.name):
            raise ControllerError(
                f"{source}: name {ep.name!r} not allowed (letters, digits, _ or -)"
            )
        if not ep.attr:
            raise ControllerError(f"{source}: must name module:ClassOrFactory")
        entry = ControllerEntry(
            ep.name, ImportFactory(ep.name, ep.module, ep.attr, source), source, ep.name
        )
        previous = out.get(ep.name)
        if previous is not None:
            if previous.factory == entry.factory:
                continue  # the same distribution found twice on sys.path
            raise _clash(ep.name, previous, entry)
        out[ep.name] = entry
    return out


def controller_entries(extra: list[str] | None = None) -> dict[str, ControllerEntry]:
    """Built-ins, entry points, then each `path/to/file.py:ClassName` in `extra`.

    Plain names in `extra` (e.g. `tdc`) are skipped: they select, they do not register.
    """
    entries = builtin_entries()
    found = list(entry_point_entries().values())
    found += [entry for entry in map(_extra_entry, extra or []) if entry is not None]
    for entry in found:
        previous = entries.get(entry.name)
        if previous is not None:
            if previous.factory == entry.factory:
                continue  # the same file:Class given twice
            raise _clash(entry.name, previous, entry)
        entries[entry.name] = entry
    return entries


def entry_name(text: str, entries: dict[str, ControllerEntry]) -> str:
    """The registry name for a controller given as a name or in the file form `path:Class`."""
    if text in entries:
        return text
    for entry in entries.values():
        if entry.source.endswith(text) or getattr(entry, "origin", None) == text:
            return entry.name
    return text


def _clash(name: str, first: ControllerEntry, second: ControllerEntry) -> ControllerError:
    return ControllerError(
        f"controller name {name!r} is defined twice: by {first.source} and by {second.source}; "
        f"rename one (its name attribute)"
    )


def _extra_entry(text: str) -> ControllerEntry | None:
    """`path/to/file.py:ClassName` -> its entry; a plain name -> None (it only selects)."""
    if ":" not in text and not text.endswith(".py"):
        return None
    left, _, attr = text.rpartition(":")
    if not left.endswith(".py") or not attr:
        raise ControllerError(
            f"--controller {text!r}: expected a controller name or path/to/file.py:ClassName"
        )
    return load_file_entry(text)


def load_file_entry(text: str) -> ControllerEntry:
    """Import `file.py:ClassName` (this executes the file) and register its class."""
    path_text, _, cls_name = text.rpartition(":")
    if not cls_name:
        raise ControllerError(f"--controller {text!r}: expected path/to/file.py:ClassName")
    cls = load_file_class(path_text, cls_name)
    factory = FileFactory(cls.name, str(Path(path_text).resolve()), cls_name, path_text)
    return ControllerEntry(cls.name, factory, path_text, text)


def make_controller(spec: ControllerSpec, entries: dict[str, ControllerEntry] | None = None) -> Any:
    """A fresh controller instance for one run; unknown names are a ControllerError."""
    entries = builtin_entries() if entries is None else entries
    if spec.name not in entries:
        raise ControllerError(
            f"controller={spec.name!r}: unknown; available: {', '.join(sorted(entries))} "
            f"(or path/to/file.py:ClassName)" + did_you_mean(spec.name, entries)
        )
    try:
        return entries[spec.name].factory(**spec.options)
    except ControllerError:
        raise
    except TypeError as exc:
        raise ControllerError(f"controller {spec.name}: bad options ({exc})") from None


def option_error(spec: ControllerSpec, entries: dict[str, ControllerEntry]) -> str | None:
    """Build the controller once, so a bad option is one line before any run: the error, or
    None when it builds (a constructor that crashes otherwise is reported per run instead)."""
    try:
        make_controller(spec, entries)
    except ConstructionError:
        return None  # reported per run, with the reason
    except ControllerError as exc:
        return str(exc)
    except Exception:  # noqa: BLE001 - reported per run, with the step and the reason
        return None
    return None
