"""How much each parameter mattered to a search's objective: a simple, documented measure
(optuna's fANOVA evaluator needs scikit-learn, which the workbench does not install).

For a range parameter: the squared Spearman rank correlation between its value and the trial
value (monotone effects); for a choice: the share of the trial values' rank variance between
its choices (eta squared). The raw scores are then divided by their sum, so they add up to 1
when any is non-zero. A non-monotone effect (an optimum inside a range) scores low on its
correlation: the importance says which parameters move the value one way, not which ones do
not matter at all. Fewer than 3 finished trials: no importance.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from workbench.study.search.space import Space

MIN_TRIALS = 3


def _ranks(values: Sequence[float]) -> np.ndarray:
    arr = np.asarray(values, float)
    order = np.argsort(arr, kind="stable")
    ranks = np.empty(len(arr))
    ranks[order] = np.arange(len(arr), dtype=float)
    for v in np.unique(arr):  # ties share their mean rank
        same = arr == v
        ranks[same] = ranks[same].mean()
    return ranks


def _spearman2(x: Sequence[float], y: np.ndarray) -> float:
    rx = _ranks(x)
    if np.ptp(rx) == 0 or np.ptp(y) == 0:
        return 0.0
    return float(np.corrcoef(rx, y)[0, 1] ** 2)


def _eta2(groups: Sequence[Any], y: np.ndarray) -> float:
    total = float(np.sum((y - y.mean()) ** 2))
    if total == 0:
        return 0.0
    between = 0.0
    for g in set(map(repr, groups)):
        inside = np.array([repr(v) == g for v in groups])
        between += inside.sum() * (y[inside].mean() - y.mean()) ** 2
    return float(between / total)


def importances(history: Sequence[dict[str, Any]], space: Space) -> dict[str, float] | None:
    """Parameter -> importance in [0, 1] (summing to 1), from a study's finished trials."""
    done = [h for h in history if h["value"] is not None and h["point"]]
    if len(done) < MIN_TRIALS:
        return None
    y = _ranks([h["value"] for h in done])
    raw = {}
    for p in space.params:
        values = [h["point"][p.name] for h in done]
        raw[p.name] = _eta2(values, y) if p.is_choice else _spearman2(values, y)
    total = sum(raw.values())
    return {k: (v / total if total > 0 else 0.0) for k, v in raw.items()}
