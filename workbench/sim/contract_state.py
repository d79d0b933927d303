"""The state a run may not leave behind (the module-state check): the plain variables of the
modules that define a controller's class, and the process's global random generators."""

from __future__ import annotations

import hashlib
import pickle
import random
import sys
import types
from pathlib import Path
from typing import Any

import numpy as np


def own_modules(controller: Any) -> list[types.ModuleType]:
    """The modules that define the controller's class and its bases (not builtins)."""
    out: list[types.ModuleType] = []
    for cls in type(controller).__mro__:
        module = sys.modules.get(cls.__module__)
        if module is not None and cls.__module__ != "builtins" and module not in out:
            out.append(module)
    return out


def module_state(modules: list[types.ModuleType]) -> dict[str, str]:
    """A fingerprint of each plain variable of the modules (not functions, classes, modules
    or other callables, whose state is code): its pickled bytes' digest, else its repr."""
    out: dict[str, str] = {}
    for module in modules:
        for name, value in list(vars(module).items()):
            if name.startswith("__") or callable(value) or isinstance(value, types.ModuleType):
                continue
            try:
                text = hashlib.sha256(pickle.dumps(value, protocol=4)).hexdigest()
            except Exception:  # noqa: BLE001 - not picklable: its repr stands for it
                text = repr(value)
            out[f"{name} in {module_label(module)}"] = text
    return out


def module_label(module: types.ModuleType) -> str:
    """A module as the user knows it: its file for a controller file, else its name."""
    path = getattr(module, "__file__", None)
    if module.__name__.startswith("_auv_controller_") and path:
        return Path(path).name
    return module.__name__


def global_rng_state() -> dict[str, bytes]:
    """The states of the process's global random generators."""
    return {
        "numpy.random": pickle.dumps(np.random.get_state(legacy=False)),
        "random": pickle.dumps(random.getstate()),
    }
