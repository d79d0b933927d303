"""Loads and builds controllers: factories for a `module:attr` or a `file.py:Class`, the
interface check, and construction with every failure turned into one ControllerError line.

Options are validated before the constructor runs, against what the controller declares: its
`options_class` dataclass if it has one, else the keyword parameters of its `__init__`. Whatever
the constructor raises (SystemExit and its own KeyboardInterrupt included: only a SIGINT to this
process is the user's, see workbench.sim.interrupts) is a ControllerError naming its file and
line; a caller's `interrupts.time_limit` on construction passes through as StepTimeout.

Factories are small frozen dataclasses (no closures) so an entry can be pickled to a worker
process, which re-imports the module or re-executes the file on first use. Loading a file
*executes* it, exactly like `import`.
"""

from __future__ import annotations

import contextlib
import hashlib
import importlib
import importlib.util
import inspect
import re
import sys
import traceback
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from controllers.base import ControllerError
from workbench.sim.controller_options import validate_options
from workbench.sim.interrupts import StepTimeout, is_user_interrupt

# a name must work as a CLI word, a table label and a bare TOML key ([controllers.NAME])
NAME_PATTERN = re.compile(r"[A-Za-z][A-Za-z0-9_-]*")


class ConstructionError(ControllerError):
    """The constructor itself failed (raised, or called sys.exit): the controller's fault, not
    a bad option, so a study reports it per run (a failed row) instead of refusing to start."""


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


def file_module_name(path: Path, prefix: str) -> str:
    """A user file's module name: a hash of its path and content, the same in every process."""
    digest = hashlib.sha256(str(path).encode() + b"\0" + path.read_bytes()).hexdigest()[:16]
    stem = re.sub(r"\W", "_", path.stem)
    return f"{prefix}_{stem}_{digest}"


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
    mod_name = file_module_name(resolved, "_auv_controller")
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
