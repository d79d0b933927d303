"""Estimator options the tests give a law, written the current way (in `estimator_options`)."""

from __future__ import annotations

from dataclasses import fields
from typing import Any

from controllers.estimator_registry import find_estimator


def small_ensemble(estimator: str, n: int = 20) -> dict[str, Any]:
    """`estimator_options` for a short test run: a small ensemble where the estimator has one
    (raw and kf have none, and an option they lack is an error there)."""
    declared = {f.name for f in fields(find_estimator(estimator).options_class)}
    return {"n_ensemble": n} if "n_ensemble" in declared else {}
