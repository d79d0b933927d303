"""The verdict of a compare report's grid that has a baseline: every controller of a
beyond-the-paper grid against TDC on the same grid point (parameter and scale, or noise and
disturbance) and seeds, on the steady 3-D RMS, with the study report's statistics and forest
plot (`workbench.report.verdict_blocks`).

A grid is read as a study: its cells grouped by their labels other than the controller (the
grid points, in cell order), one scenario, the controllers in cell order and TDC the baseline.
"""

from __future__ import annotations

from typing import Any

from workbench.report.blocks import Block, Writer
from workbench.report.tables import Results
from workbench.report.verdict_blocks import verdict_blocks
from workbench.study.beyond_grids import TDC

METRIC = "rms_steady_3d"  # the grids' headline number (workbench.report.beyond_stats)


def grid_study(exp: dict[str, Any], baseline: str = TDC) -> dict[str, Any] | None:
    """The grid as the study dict the verdict reads; None without the baseline or another
    controller."""
    points: list[tuple] = []
    controllers: list[str] = []
    grid = []
    for i, cell in enumerate(exp["cells"]):
        labels = dict(cell["labels"])
        ctrl = str(labels.pop("controller", ""))
        key = tuple(labels.items())
        if key not in points:
            points.append(key)
        if ctrl not in controllers:
            controllers.append(ctrl)
        grid.append(
            {"cell": i, "point": points.index(key), "scenario": 0,
             "controller": controllers.index(ctrl)}
        )  # fmt: skip
    if baseline not in controllers or len(controllers) < 2:
        return None
    seeds = sorted({s for c in exp["cells"] for s in c.get("seeds", [])})
    meta = {
        "baseline": baseline,
        "baseline_index": controllers.index(baseline),
        "metrics": [METRIC],
        "seeds": seeds,
        "scenarios": [exp["title"]],
        "controllers": controllers,
        "sweeps": [],
        "point_labels": [", ".join(map(_label, key)) for key in points],
        "grid": grid,
    }
    return {"name": exp["name"], "title": exp["title"], "experiments": [exp["name"]], "meta": meta}


def _label(item: tuple[str, Any]) -> str:
    """A grid label as it reads: a number with its name (`scale 0.5`), a text as it is."""
    key, value = item
    return f"{key} {value:g}" if isinstance(value, int | float) else str(value)


def grid_verdict(res: Results, exp: dict[str, Any], w: Writer) -> list[Block]:
    """The verdict and forest plot of one grid (no warnings: the grids vary the conditions on
    purpose), or nothing when it has no baseline."""
    study = grid_study(exp)
    if study is None:
        return []
    return verdict_blocks(res, w, study, name=exp["name"], warn=False)
