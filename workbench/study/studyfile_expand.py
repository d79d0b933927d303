"""A validated study file expanded into cells: sweep point x scenario x controller, as one
`Study` of one experiment, with the grid the report pairs cells by."""

from __future__ import annotations

from typing import Any

from workbench.sim.registry import ControllerSpec
from workbench.study.base import Study
from workbench.study.experiments import Cell, Experiment, shortened
from workbench.study.studyfile_model import StudyFile
from workbench.study.studyfile_scenarios import build_scenario
from workbench.study.sweeps import sweep_points, with_field, with_option


def points(study: StudyFile) -> list[dict[str, Any]]:
    """The cartesian product of the sweeps, in file order ([{}] without sweeps)."""
    return sweep_points(study.sweeps)


def to_study(
    study: StudyFile, *, quick: bool = False, seeds: tuple[int, ...] | None = None
) -> Study:
    """The study's cells: sweep point x scenario x controller, every run of every cell traced
    (figures draw seed 0; a metric computed from traces reads every seed).

    Labels are for display only; the report pairs cells by their grid position (meta.grid) and
    finds runs by scenario digest + controller spec key."""
    if seeds is None:
        seeds = study.seeds[:2] if quick else study.seeds
    cells: list[Cell] = []
    grid: list[dict[str, int]] = []
    for p, point in enumerate(points(study)):
        for j, entry in enumerate(study.scenarios):
            sc = entry.scenario
            where = f"{study.path.name}: sweep point {point} ({entry.label!r})"
            data = entry.data
            for name, value in point.items():
                if not name.startswith("controller."):
                    data = with_field(data, sc, name, value)
                    sc = build_scenario(data, entry.default_name, study.steady_start, where)
            if quick:
                sc = shortened(sc)
            for k, ctrl in enumerate(study.controllers):
                opts = dict(ctrl.spec.options)
                for sweep in study.sweeps:
                    target = sweep.controller
                    if target is not None and target[0] == ctrl.label:
                        opts = with_option(opts, target[1], point[sweep.field])
                spec = ControllerSpec(ctrl.spec.name, opts, ctrl.label)
                labels = {"scenario": entry.label, **point, "controller": ctrl.label}
                grid.append({"cell": len(cells), "point": p, "scenario": j, "controller": k})
                cells.append(Cell(labels, sc, spec, tuple(seeds), traced=True, trace_all=True))
    exp = Experiment(
        name=f"study_{study.name}",
        title=study.title,
        paper_ref="",
        kind="study",
        cells=tuple(cells),
        part="study",
        verdict=False,
        timed="step_time" in study.metrics,
    )
    meta = {
        "file": study.path.name,
        "baseline": study.baseline,
        "baseline_index": [c.label for c in study.controllers].index(study.baseline),
        "metrics": list(study.metrics),
        "metric_specs": dict(study.metric_specs),
        "steady_start": study.steady_start,
        "seeds": list(seeds),
        "scenarios": [e.label for e in study.scenarios],
        "controllers": [c.label for c in study.controllers],
        "sweeps": [{"field": s.field, "values": list(s.values)} for s in study.sweeps],
        "grid": grid,
        "quick": quick,
    }
    return Study(study.name, study.title, "study", (exp,), study.description, meta)
