"""Study dicts of the search tests: a short hold scenario with very small noise, and the
planted controllers of tests/helpers/search_controllers.py."""

from __future__ import annotations

from pathlib import Path
from typing import Any

HELPERS = Path(__file__).resolve().parent / "search_controllers.py"
SHIFTED = f"{HELPERS}:ShiftedPD"
LIMITED = f"{HELPERS}:LimitedPD"

HOLD: dict[str, Any] = {
    "label": "hold",
    "base": "paper-case1",
    "T": 0.1,
    "duration": 14.0,
    "steady_start": 10.0,
    "divergence_bound": 2.0,
    "reference": {"kind": "step", "target": [0.0, 0.0, 0.0]},
    "noise": {"q": [1e-8, 1e-8, 1e-8], "r": [1e-8, 1e-8, 1e-8]},
}
STRESS_SPACE = {"drag_scale": {"low": 0.5, "high": 2.0}, "current.x": {"low": 0.0, "high": 0.5}}


def tune_study(trials: int = 30, **search: Any) -> dict[str, Any]:
    return {
        "title": "planted optimum",
        "seeds": 2,
        "scenario": [HOLD],
        "controller": [{"label": "shifted", "name": SHIFTED}],
        "search": {
            "use": "tune",
            "trials": trials,
            "heldout_seeds": [10, 11, 12],
            "objective": {"metric": "rms_steady", "axes": "x"},
            "space": {"shifted": {"a": {"low": 0.0, "high": 1.0}, "b": {"low": 0.0, "high": 1.0}}},
            **search,
        },
    }


def stress_study(trials: int = 30, controller: str = LIMITED, **search: Any) -> dict[str, Any]:
    return {
        "title": "planted failure",
        "seeds": 2,
        "scenario": [HOLD],
        "controller": [{"label": "limited", "name": controller}],
        "search": {
            "use": "stress",
            "trials": trials,
            "bound": 0.5,
            "objective": {"metric": "max_err_steady", "axes": "max"},
            "space": {"scenario": STRESS_SPACE},
            **search,
        },
    }
