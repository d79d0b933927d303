"""Every experiment `compare` runs: the paper's tables and readings, then the beyond-the-paper
grids. One place lists them, so no module is found by trying to import it."""

from __future__ import annotations

from workbench.study import beyond
from workbench.study.experiments import (
    Experiment,
    Plan,
    paper_experiments,
    reading_experiments,
)


def all_experiments(plan: Plan) -> list[Experiment]:
    """Paper + readings + beyond the paper, in report order."""
    return paper_experiments(plan) + reading_experiments(plan) + beyond.experiments(plan)
