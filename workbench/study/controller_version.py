"""The code version of each controller's runs: the workbench's code, plus a plug-in's own source.

A run id hashes the code version (workbench.study.results.run_id). The workbench's own code
(laws, simulation, study layer, numerical distributions: `code_version()`) enters every run;
a controller that is not built-in adds its own source: a file given as `path.py:Class` and
the modules beside it that it imports (the same folder, recursively), or an installed
plug-in's module with its distribution's version. So editing one plug-in changes the run ids
of its cells only, and `--resume` reruns just those; the built-in controllers' runs, and
every other plug-in's, are reused. (What a plug-in imports from installed distributions is
covered by those distributions' versions where they are numerical ones: `RESULT_DISTRIBUTIONS`.)

`CodeVersion` is the workbench's version string itself (rows record it and the cache prunes by
it), carrying the plug-ins' digests; `spec_version` is what a run id of a spec hashes.
"""

from __future__ import annotations

import ast
import hashlib
import importlib.util
from collections.abc import Iterable
from pathlib import Path
from typing import Any

from workbench.sim.registry import ControllerSpec


class CodeVersion(str):
    """The workbench's code version (a plain string to everything that stores it), with the
    source digest of each plug-in controller by registry name (`controllers`)."""

    controllers: dict[str, str]

    def __new__(cls, code: str, controllers: dict[str, str] | None = None) -> CodeVersion:
        self = super().__new__(cls, code)
        self.controllers = dict(controllers or {})
        return self

    def __reduce__(self) -> tuple[Any, ...]:
        return (CodeVersion, (str(self), self.controllers))

    def for_spec(self, spec: ControllerSpec) -> str:
        digest = self.controllers.get(spec.name)
        return str(self) if digest is None else f"{self}+{spec.name}:{digest}"


def spec_version(version: str, spec: ControllerSpec) -> str:
    """The version a run id of `spec` hashes: the code version, plus the plug-in's source."""
    return version.for_spec(spec) if isinstance(version, CodeVersion) else version


def local_sources(path: Path) -> list[Path]:
    """The file and the modules beside it that it imports (recursively), in a fixed order."""
    seen: dict[Path, None] = {}
    todo = [path.resolve()]
    while todo:
        file = todo.pop()
        if file in seen or not file.is_file():
            continue
        seen[file] = None
        todo += _imported_files(file)
    return sorted(seen)


def _imported_files(file: Path) -> list[Path]:
    """Files of the folder of `file` (or of its package, for relative imports) it imports."""
    try:
        tree = ast.parse(file.read_bytes())
    except (SyntaxError, ValueError):
        return []  # the loader reports a broken file; its bytes are hashed all the same
    names: list[str] = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names += [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:  # relative: the module, or each name as a module of the package
                base = f"{node.module}." if node.module else ""
                names += [node.module] if node.module else []
                names += [base + a.name for a in node.names]
            elif node.module:
                names.append(node.module)
    out = []
    for name in names:
        parts = name.split(".")
        for n in range(len(parts), 0, -1):  # a.b.c -> a/b/c.py, a/b/__init__.py, a/__init__.py
            stem = file.parent.joinpath(*parts[:n])
            for candidate in (stem.with_suffix(".py"), stem / "__init__.py"):
                if candidate.is_file():
                    out.append(candidate)
    return out


def _digest(files: Iterable[Path], extra: str = "") -> str:
    h = hashlib.sha256(extra.encode())
    for f in files:
        h.update(f.name.encode() + b"\0")
        h.update(f.read_bytes())
    return h.hexdigest()[:16]


def controller_digest(entry: Any) -> str | None:
    """The source digest of a registered controller; None for a built-in one (the workbench's
    code version covers it) and for one whose source cannot be found (its runs then key on
    the workbench's version and its name alone)."""
    if str(getattr(entry, "source", "")).startswith("built-in"):
        return None
    factory = getattr(entry, "factory", None)
    path = getattr(factory, "path", None)
    if path is not None:  # a file given as path.py:Class
        return _digest(local_sources(Path(path)), getattr(factory, "attr", ""))
    module = getattr(factory, "module", None)
    if module is None:
        return None
    try:
        found = importlib.util.find_spec(module)
    except (ImportError, ValueError):
        return None
    if found is None or not found.origin or not Path(found.origin).is_file():
        return None
    return _digest(local_sources(Path(found.origin)), str(entry.source))


def code_version_of(code: str, entries: dict[str, Any], names: Iterable[str]) -> CodeVersion:
    """The run version for controllers `names` (the registry names the cells use)."""
    digests = {}
    for name in sorted(set(names)):
        entry = entries.get(name)
        digest = controller_digest(entry) if entry is not None else None
        if digest is not None:
            digests[name] = digest
    return CodeVersion(code, digests)
