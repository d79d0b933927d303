"""What a controller hands back to the runner, checked, and a failed run's reason in words.

A command must be 3 finite real numbers, an estimate a pair of 3 real numbers each, `info()` a
dict of real numbers; anything else becomes the reason of a failed run, naming the controller's
file and line when it raised.
"""

from __future__ import annotations

import inspect
import math
import traceback
from itertools import chain
from pathlib import Path
from typing import Any

import numpy as np


def info_floats(info: Any) -> tuple[dict[str, float], str]:
    """info()'s result as {str: float}, or {} and why it is not a dict of real numbers."""
    if not isinstance(info, dict):
        return {}, f"info() returned {type(info).__name__}, not a dict of numbers"
    out = {}
    for key, val in info.items():
        bad = isinstance(val, (str, bytes, complex, np.complexfloating))
        try:
            out[str(key)] = math.nan if bad else float(val)
        except (TypeError, ValueError):
            bad = True
        if bad:
            return {}, f"info() value {key!r}={_describe(val)} is not a real number"
    return out, ""


def timeout_reason(deadline_hit: bool, budget_s: float | None, deadline_s: float | None) -> str:
    if deadline_hit and deadline_s is not None:
        return f"the run did not finish within its deadline {deadline_s:g} s (stopped)"
    ms = f"{budget_s * 1e3:g} ms"
    return f"step had not returned after {ms}, over the budget {ms} (stopped)"


def raised(what: str, exc: BaseException, controller: Any) -> str:
    """'<what> raised Type: message (file.py, line N)': the deepest frame in the controller's
    own file, else the deepest frame of all (where it was raised)."""
    frames = traceback.extract_tb(exc.__traceback__)[1:]  # the first frame is the runner's
    try:
        own = Path(inspect.getsourcefile(type(controller)) or "").resolve()
    except TypeError:
        own = None
    mine = [f for f in frames if own is not None and Path(f.filename).resolve() == own]
    where = (mine or frames)[-1:] if frames else []
    at = f" ({Path(where[0].filename).name}, line {where[0].lineno})" if where else ""
    text = str(exc) if not isinstance(exc, SystemExit) else f"exit status {exc.code!r}"
    return f"{what} raised {type(exc).__name__}{': ' + text if text else ''}{at}"


def traceback_text(exc: BaseException) -> str:
    return "".join(traceback.format_exception(type(exc), exc, exc.__traceback__))


def estimates(est: list, done: int) -> tuple[np.ndarray, np.ndarray, tuple[int, str] | None]:
    """eta_hat, v_hat as (m, 3) float arrays, and (first bad step, reason) if an estimate is
    not a pair of 3 real numbers (the arrays are then valid up to that step)."""
    if not est:
        nan = np.full((done, 3), np.nan)
        return nan, nan, None
    try:
        if not all(isinstance(e, (tuple, list)) and len(e) == 2 for e in est):
            raise ValueError("not a pair")
        eta_hat, v_hat = _real_rows([e[0] for e in est]), _real_rows([e[1] for e in est])
    except Exception:  # noqa: BLE001 - find the first bad one (slow path, failures only)
        pass
    else:
        return eta_hat, v_hat, None
    for j, e in enumerate(est):
        try:
            _estimate_pair(e)
        except Exception as exc:  # noqa: BLE001
            good = est[:j]
            rows = (_real_rows([g[0] for g in good]), _real_rows([g[1] for g in good]))
            return *rows, (j, f"estimate() returned {_describe(e)}: {exc}")
    raise AssertionError("unreachable: some estimate failed to convert")


def _estimate_pair(e: Any) -> None:
    """Raises unless `e` is (eta_hat, v_hat): a tuple or list of two arrays of 3 numbers."""
    if not isinstance(e, (tuple, list)) or len(e) != 2:
        raise ValueError("expected a pair (eta_hat, v_hat), each 3 real numbers")
    _real_rows([e[0]]), _real_rows([e[1]])


def _real_rows(rows: list) -> np.ndarray:
    if not rows:
        return np.zeros((0, 3))
    if any(isinstance(r, np.ma.MaskedArray) and np.ma.is_masked(r) for r in rows):
        raise ValueError("masked entries are not numbers")
    arr = np.array(rows)
    if arr.dtype.kind not in "fiu" or arr.shape != (len(rows), 3):
        raise ValueError("expected (eta_hat, v_hat), each 3 real numbers")
    return arr.astype(float).reshape(len(rows), 3)


def _describe(value: Any) -> str:
    text = repr(value)
    return text if len(text) <= 80 else text[:77] + "..."


def log_rows(rows: list) -> np.ndarray:
    """The loop's lists of 3 floats as a float (m, 3) array (also for m = 0); read as one flat
    stream, which is several times cheaper than np.array on a list of lists."""
    return np.fromiter(chain.from_iterable(rows), float, 3 * len(rows)).reshape(len(rows), 3)


def command_floats(tau: Any) -> list[float] | str:
    """tau as 3 finite floats, or the problem in words (wrong type, shape or non-finite)."""
    if isinstance(tau, np.ma.MaskedArray):
        if np.ma.is_masked(tau):
            return "step returned a masked array with masked entries, not 3 real forces"
        tau = np.asarray(tau.data)
    if tau.__class__ is np.ndarray and tau.shape == (3,) and tau.dtype.kind == "f":
        values = tau.tolist()
    else:
        try:
            arr = np.asarray(tau)
        except Exception:  # noqa: BLE001 - whatever it is, it is not 3 forces
            return f"step returned {type(tau).__name__}, not an array of 3 forces"
        if arr.dtype.kind not in "fiu":
            kind = "complex numbers" if arr.dtype.kind == "c" else f"dtype {arr.dtype}"
            return f"step returned {type(tau).__name__} of {kind}, not 3 real forces"
        if arr.shape != (3,):
            return f"step returned shape {arr.shape}, expected (3,)"
        values = np.asarray(arr, dtype=float).view(np.ndarray).tolist()
    a, b, c = values
    if not (math.isfinite(a) and math.isfinite(b) and math.isfinite(c)):
        return f"step returned a non-finite command {values}"
    return [float(a), float(b), float(c)]
