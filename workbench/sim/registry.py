"""Finds controllers by name: built-ins, installed plug-ins and files named on the command line.

Sources, in the order they are merged (a name defined twice is a ControllerError naming both):
  - built-ins (`BUILTINS`), imported only when used so a missing optional solver hurts its user;
  - installed distributions declaring the entry-point group `auv_workbench.controllers`
    (`name = "package.module:ClassOrFactory"`), imported only when used;
  - `path/to/file.py:ClassName` given with `--controller` (repeatable).
    Loading a file *executes* it, exactly like `import`.

A controller *spec* is a name plus options; `make_controller(spec)` builds a fresh instance
(every run gets its own, so no state leaks between runs or processes). Options are validated
before the constructor runs, against what the controller declares: its `options_class`
dataclass if it has one, else the keyword parameters of its `__init__`. Whatever the
constructor raises (SystemExit and its own KeyboardInterrupt included: only a SIGINT to this
process is the user's, see workbench.sim.interrupts) is a ControllerError naming its file and
line; a caller's `interrupts.time_limit` on construction passes through as StepTimeout.

Factories are small frozen dataclasses (no closures) so an entry can be pickled to a worker
process, which re-imports the module or re-executes the file on first use.
"""

from __future__ import annotations

import contextlib
import dataclasses
import functools
import hashlib
import importlib
import importlib.metadata
import importlib.util
import inspect
import logging
import re
import sys
import traceback
import typing
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from controllers.base import ControllerError, convert_text
from controllers.estimator_registry import NAMESPACE, EstimatorEntry, find_estimator
from workbench.errors import did_you_mean
from workbench.sim.controller_options import (
    carries_estimator,
    estimator_aliases,
    options_schema,
    type_name,
    validate_options,
)
from workbench.sim.interrupts import StepTimeout, is_user_interrupt

ENTRY_POINT_GROUP = "auv_workbench.controllers"

# name -> (module, class): imported lazily so a missing optional solver only hurts its user
BUILTINS: dict[str, tuple[str, str]] = {
    "linear": ("controllers.linear", "LinearController"),
    "tdc": ("controllers.tdc", "TDCController"),
    "enkf_tde": ("controllers.enkf_tde", "EnKFTDEController"),
    "kf_tde": ("controllers.enkf_tde", "KFTDEController"),
    "mpc": ("controllers.mpc", "MPCController"),
}

# a name must work as a CLI word, a table label and a bare TOML key ([controllers.NAME])
NAME_PATTERN = re.compile(r"[A-Za-z][A-Za-z0-9_-]*")
# `--controller-opt estimator.KEY=VALUE`: an option of the controller's estimator
ESTIMATOR_PREFIX = "estimator."


class ConstructionError(ControllerError):
    """The constructor itself failed (raised, or called sys.exit): the controller's fault, not
    a bad option, so a study reports it per run (a failed row) instead of refusing to start."""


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


# --- factories ------------------------------------------------------------------------------------


@dataclass(frozen=True)
class ImportFactory:
    """Builds `module:attr` (a class or factory), importing the module on first call."""

    name: str
    module: str
    attr: str
    where: str  # how errors name the source, e.g. "entry point sm (distribution x 1.0)"
    strict_name: bool = True  # the instance must carry this registry name (not for built-ins)

    def load(self) -> Any:
        try:
            obj: Any = importlib.import_module(self.module)
        except Exception as exc:  # noqa: BLE001 - the plug-in's problem, reported in one line
            raise ControllerError(
                f"{self.where}: cannot import module {self.module}: {_one_line(exc)}"
            ) from None
        for part in self.attr.split("."):
            if not hasattr(obj, part):
                raise ControllerError(f"{self.where}: module {self.module} has no {self.attr!r}")
            obj = getattr(obj, part)
        if inspect.isclass(obj):
            check_interface(obj, self.where)
        elif not callable(obj):
            raise ControllerError(f"{self.where}: {self.module}:{self.attr} is not callable")
        return obj

    def __call__(self, **options: Any) -> Any:
        return build(self.load(), options, self.name, self.where, self.strict_name)


@dataclass(frozen=True)
class FileFactory:
    """Builds class `attr` of a Python file; executes the file once per process (and content)."""

    name: str
    path: str  # absolute, so a worker process with another cwd finds it
    attr: str
    shown: str = field(default="", compare=False)  # the path as the user wrote it

    def load(self) -> Any:
        return load_file_class(self.path, self.attr, self.shown or self.path)

    def __call__(self, **options: Any) -> Any:
        where = f"{self.shown or self.path}:{self.attr}"
        return build(self.load(), options, self.name, where, True)


# --- building and validating ----------------------------------------------------------------------


def check_interface(cls: type, where: str) -> None:
    """A class must have `name` (a class attribute), `reset(ctx)` and `step(obs)`."""
    for member, arg in (("reset", "ctx"), ("step", "obs")):
        method = getattr(cls, member, None)
        if not callable(method):
            raise ControllerError(
                f"{where}: not a controller: missing method {member}(self, {arg})"
            )
        try:
            inspect.signature(method).bind(None, None)
        except TypeError:
            raise ControllerError(
                f"{where}: {member}() must take exactly one argument besides self ({arg})"
            ) from None
        except ValueError:  # no signature (a builtin); trust it
            pass
    name = getattr(cls, "name", None)
    if not isinstance(name, str) or not NAME_PATTERN.fullmatch(name):
        raise ControllerError(
            f"{where}: needs a class attribute name = '...' (letters, digits, _ or -, starting "
            f"with a letter); got {name!r}"
        )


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
        if key not in hints:
            allowed = ", ".join(sorted(f.name for f in dataclasses.fields(schema))) or "none"
            raise ControllerError(
                f"{owner}: unknown option {key!r}; allowed: {allowed}" + did_you_mean(key, hints)
            )
        out[key] = _from_text(owner, key, hints[key], text)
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
        est_hints = typing.get_type_hints(find_estimator(name).options_class)
    except ControllerError as exc:
        raise ControllerError(f"{owner}: {exc}") from None
    where = f"{owner}: estimator {name}"
    if nested:  # an unknown key stays text: the estimator's check names it
        out[NAMESPACE] = {
            k: _from_text(where, f"{NAMESPACE}.{k}", est_hints[k], t) if k in est_hints else t
            for k, t in nested.items()
        }
    for key, text in flat.items():  # deprecated; dropped later if the estimator lacks it
        out[key] = _from_text(where, key, est_hints[key], text) if key in est_hints else text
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


def user_prints_to_stderr() -> Any:
    """While user code is imported or built in the tool's own process, its print() goes to
    stderr: stdout is the tool's (`run --json`, the lines of `study`)."""
    if sys.stderr is None:
        return contextlib.nullcontext()
    return contextlib.redirect_stdout(sys.stderr)


def build(target: Any, options: dict[str, Any], name: str, where: str, strict_name: bool) -> Any:
    """Validate options, construct, and check what came out."""
    owner = f"controller {name} ({where})"
    converted = validate_options(target, options, owner)
    try:
        with user_prints_to_stderr():
            obj = target(**converted)
    except (ControllerError, StepTimeout):
        raise  # StepTimeout: the caller's time limit on construction (interrupts.time_limit)
    except BaseException as exc:  # noqa: BLE001 - SystemExit too: the controller's, not ours
        if isinstance(exc, KeyboardInterrupt) and is_user_interrupt():
            raise
        why = _one_line(exc) if not isinstance(exc, SystemExit) else f"SystemExit: {_exit(exc)}"
        raise ConstructionError(
            f"{owner}: construction failed: {why}{_location(exc, target)}"
        ) from None
    for member in ("reset", "step"):
        if not callable(getattr(obj, member, None)):
            raise ControllerError(f"{owner}: not a controller: the object has no {member}()")
    obj_name = getattr(obj, "name", None)
    if strict_name and obj_name != name:
        raise ControllerError(
            f"{owner}: the instance calls itself {obj_name!r}; its name attribute must be {name!r}"
        )
    return obj


def describe(entry: ControllerEntry) -> list[tuple[str, str, str]]:
    """(option, type, default) for `list --verbose`; ('**options', 'any', ...) if undeclared.
    A law's deprecated flat names of estimator options are listed as aliases."""
    schema, defaults = options_schema(entry.target())
    if schema is None:
        return [("**options", "any", "checked by the controller")]
    rows = _dataclass_rows(schema, defaults)
    if carries_estimator(schema):
        rows = [
            (o, "table", "{} (the estimator's own options, see Estimators)")
            if o == NAMESPACE
            else (o, k, d)
            for o, k, d in rows
        ]
    for alias in estimator_aliases(schema):
        rows.append((alias, "deprecated", f"{NAMESPACE}.{alias}"))
    return rows


def describe_estimator(entry: EstimatorEntry) -> list[tuple[str, str, str]]:
    """(option, type, default) of an estimator's options class: what estimator_options takes."""
    return _dataclass_rows(entry.options_class, {})


def _dataclass_rows(schema: type, defaults: dict[str, Any]) -> list[tuple[str, str, str]]:
    hints = typing.get_type_hints(schema)
    rows = []
    for f in dataclasses.fields(schema):
        if f.name in defaults:
            default = repr(defaults[f.name])
        elif f.default is not dataclasses.MISSING:
            default = repr(f.default)
        elif f.default_factory is not dataclasses.MISSING:
            default = repr(f.default_factory())
        else:
            default = "(required)"
        rows.append((f.name, type_name(hints.get(f.name, Any)), default))
    return rows


def batch_support(entry: ControllerEntry) -> str:
    """Whether the controller steps many seeds at once (`list --verbose`, the reference)."""
    target = entry.target()
    if not (
        callable(getattr(target, "reset_batch", None))
        and callable(getattr(target, "step_batch", None))
    ):
        return "no: runs per seed"
    schema, _ = options_schema(target)
    if carries_estimator(schema):
        return "yes, with an estimator that has a batch version (else per seed)"
    return "yes"


def _exit(exc: SystemExit) -> str:
    return f"exit status {exc.code!r}"


def _location(exc: BaseException, target: Any) -> str:
    """' (file.py, line N)': the deepest frame of the traceback in the file defining `target`
    (the controller's own code), else the deepest frame of all (where it was raised)."""
    frames = traceback.extract_tb(exc.__traceback__)[1:]  # the first frame is build's
    try:
        own = Path(inspect.getsourcefile(target) or "").resolve()
    except TypeError:
        own = None
    mine = [f for f in frames if own is not None and Path(f.filename).resolve() == own]
    where = (mine or frames)[-1:]
    return f" ({Path(where[0].filename).name}, line {where[0].lineno})" if where else ""


def _one_line(exc: BaseException) -> str:
    text = " ".join(str(exc).split())
    return f"{type(exc).__name__}: {text}" if text else type(exc).__name__


# --- discovery ------------------------------------------------------------------------------------


def builtin_entries() -> dict[str, ControllerEntry]:
    out: dict[str, ControllerEntry] = {}
    for name, (module, cls) in BUILTINS.items():
        factory = ImportFactory(name, module, cls, f"built-in {module}", strict_name=False)
        out[name] = ControllerEntry(name, factory, f"built-in ({module})", name)
    return out


def entry_point_entries() -> dict[str, ControllerEntry]:
    """Controllers of installed distributions (group `auv_workbench.controllers`), not imported.

    A broken plug-in breaks only its own name, never a command that does not use it: one named
    like a built-in is skipped (the built-in keeps its name) and one with a name that is not
    allowed too, each with a warning on the `workbench` logger; two plug-ins of one name, or
    one that names no object, stay registered but fail, naming why, when used."""
    out: dict[str, ControllerEntry] = {}
    builtin = set(BUILTINS)
    for ep in importlib.metadata.entry_points(group=ENTRY_POINT_GROUP):
        dist = getattr(ep, "dist", None)
        dist_text = f"{dist.name} {dist.version}" if dist is not None else "unknown distribution"
        source = f"entry point {ep.name} = {ep.value} (distribution {dist_text})"
        if not NAME_PATTERN.fullmatch(ep.name):
            _warn_once(f"{source}: skipped: name {ep.name!r} not allowed (letters, digits, _ or -)")
            continue
        if ep.name in builtin:
            _warn_once(
                f"{source}: skipped: {ep.name!r} is a built-in controller's name (the built-in "
                "is used); the plug-in must be renamed"
            )
            continue
        factory: Any = ImportFactory(ep.name, ep.module, ep.attr, source)
        if not ep.attr:
            factory = BrokenFactory(ep.name, f"{source}: must name module:ClassOrFactory")
        entry = ControllerEntry(ep.name, factory, source, ep.name)
        previous = out.get(ep.name)
        if previous is not None:
            if previous.factory == entry.factory:
                continue  # the same distribution found twice on sys.path
            why = str(_clash(ep.name, previous, entry))
            entry = ControllerEntry(ep.name, BrokenFactory(ep.name, why), previous.source, ep.name)
        out[ep.name] = entry
    return out


@dataclass(frozen=True)
class BrokenFactory:
    """The factory of a plug-in that cannot be built (two of one name, no object named):
    using it is a ControllerError naming why; the other controllers are unaffected."""

    name: str
    reason: str

    def load(self) -> Any:
        raise ControllerError(self.reason)

    def __call__(self, **options: Any) -> Any:
        raise ControllerError(self.reason)


@functools.cache
def _warn_once(text: str) -> None:
    """A warning about the installed plug-ins, once per process (the registry is read often)."""
    logging.getLogger("workbench").warning("warning: %s", text)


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


def load_file_class(path_text: str, cls_name: str, shown: str = "") -> type:
    """The class `cls_name` of a Python file, checked against the controller interface."""
    module = load_file_module(path_text, shown)
    path_text = shown or path_text
    where = f"{path_text}:{cls_name}"
    cls = getattr(module, cls_name, None)
    if cls is None:
        found = sorted(
            n for n, v in vars(module).items() if inspect.isclass(v) and hasattr(v, "step")
        )
        hint = f"; controller classes there: {', '.join(found)}" if found else ""
        raise ControllerError(f"{path_text}: no class {cls_name!r}{hint}")
    if not inspect.isclass(cls):
        raise ControllerError(f"{where}: is a {type(cls).__name__}, not a class")
    check_interface(cls, where)
    return cls


def load_file_module(path_text: str, shown: str = "") -> Any:
    """Execute a Python file as a module, once per process for the same path and content.

    The module name is a hash of path and content, the same in every process, so a worker
    that gets a pickled factory loads the same file under the same name.
    """
    path = Path(path_text)
    path_text = shown or path_text
    if not path.is_file():
        raise ControllerError(f"--controller {path_text!r}: file not found")
    resolved = path.resolve()
    data = resolved.read_bytes()
    digest = hashlib.sha256(str(resolved).encode() + b"\0" + data).hexdigest()[:16]
    stem = re.sub(r"\W", "_", path.stem)
    mod_name = f"_auv_controller_{stem}_{digest}"
    if mod_name in sys.modules:
        return sys.modules[mod_name]
    spec = importlib.util.spec_from_file_location(mod_name, resolved)
    if spec is None or spec.loader is None:
        raise ControllerError(f"{path_text}: cannot be loaded as a Python module")
    module = importlib.util.module_from_spec(spec)
    sys.modules[mod_name] = module  # dataclasses and pickle look classes up here
    try:
        with user_prints_to_stderr():
            spec.loader.exec_module(module)
    except BaseException as exc:  # noqa: BLE001 - the user's file, reported in one line
        del sys.modules[mod_name]
        if isinstance(exc, StepTimeout) or (
            isinstance(exc, KeyboardInterrupt) and is_user_interrupt()
        ):
            raise
        raise ControllerError(
            f"{path_text}: import failed{_line_in(exc, resolved)}: {_one_line(exc)}"
        ) from None
    return module


def _line_in(exc: BaseException, path: Path) -> str:
    """' at line N' of the deepest frame of the traceback that is in the user's file."""
    if isinstance(exc, SyntaxError) and exc.lineno:
        return f" at line {exc.lineno}"
    lines = [f.lineno for f in traceback.extract_tb(exc.__traceback__) if Path(f.filename) == path]
    return f" at line {lines[-1]}" if lines else ""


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
