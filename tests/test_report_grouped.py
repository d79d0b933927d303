"""The report's grouped passes over many cells give what the per-cell code gave: the verdict's
pairs frame (runs paired by seed with the baseline's, duplicates and missing seeds included)
and the summary's sweep labels (looked up, not scanned)."""

from __future__ import annotations

import math

import numpy as np
import pandas as pd

from workbench.report import study_display
from workbench.report import verdict as vd
from workbench.report.study_tables import study_cells, study_data
from workbench.report.tables import Results


def _per_cell_pairs(res: Results, study: dict) -> pd.DataFrame:
    """The pairs frame by one pandas lookup per cell (the rule the grouped pass keeps)."""
    meta = study["meta"]
    grid = [g for _, g in study_cells(res, study)]
    runs = study_data(res, study).runs
    ok = runs[runs["status"] == "ok"]
    by_cell = {int(k): g.drop_duplicates("seed").set_index("seed") for k, g in ok.groupby("cell")}
    base_k = meta["baseline_index"]
    base = {(g["point"], g["scenario"]): i for i, g in enumerate(grid) if g["controller"] == base_k}
    parts = []
    for i, g in enumerate(grid):
        j = base.get((g["point"], g["scenario"]))
        if g["controller"] == base_k or j is None or i not in by_cell or j not in by_cell:
            continue
        mine, theirs = by_cell[i], by_cell[j]
        seeds = [s for s in mine.index if s in theirs.index]
        if not seeds:
            continue
        for m in vd.verdict_metrics(res, study):
            parts.append(pd.DataFrame({
                "metric": m.name, "point": g["point"], "scenario": g["scenario"],
                "controller": g["controller"], "seed": seeds,
                "value": vd.metric_values(mine.loc[seeds], m),
                "baseline_value": vd.metric_values(theirs.loc[seeds], m),
                "run_id": mine.loc[seeds, "run_id"].to_numpy(object),
                "baseline_run_id": theirs.loc[seeds, "run_id"].to_numpy(object),
            }))  # fmt: skip
    return pd.concat(parts, ignore_index=True) if parts else pd.DataFrame()


def _study(points: int, controllers: int, seeds: int) -> tuple[Results, dict]:
    """Cells of a sweep x controllers; some runs failed, one seed run twice, one missing."""
    rng = np.random.default_rng(5)
    cells, rows, grid = [], [], []
    for p in range(points):
        for k in range(controllers):
            ids = [f"p{p}-c{k}-s{s}" for s in range(seeds)]
            if p == 1 and k == 1:
                ids = [*ids, ids[0]]  # a seed listed twice: the first run counts
            cells.append({"labels": {"scenario": "s", "drag": p, "controller": f"c{k}"},
                          "run_ids": ids, "seeds": list(range(len(ids)))})  # fmt: skip
            grid.append({"cell": len(grid), "point": p, "scenario": 0, "controller": k})
            for s, rid in enumerate(ids[:seeds]):
                if p == 2 and k == 0 and s == 1:
                    continue  # the baseline lacks a seed here
                status = "failed" if (p + k + s) % 7 == 3 else "ok"
                x = rng.lognormal(size=3)
                rows.append({"run_id": rid, "seed": s, "status": status, "rms_whole_x": x[0],
                             "rms_whole_y": x[1], "rms_whole_z": x[2],
                             "rms_steady_x": x[2], "rms_steady_y": x[0],
                             "rms_steady_z": x[1]})  # fmt: skip
    manifest = {"experiments": [{"name": "study_grid", "cells": cells}]}
    meta = {"baseline": "c0", "baseline_index": 0, "metrics": ["rms_whole", "rms_steady"],
            "seeds": list(range(seeds)), "scenarios": ["s"],
            "controllers": [f"c{k}" for k in range(controllers)],
            "sweeps": [{"field": "drag", "values": list(range(points))}],
            "grid": grid}  # fmt: skip
    study = {"name": "grid", "experiments": ["study_grid"], "meta": meta}
    return Results(manifest, pd.DataFrame(rows), None), study


def test_the_grouped_pairs_frame_equals_the_per_cell_one() -> None:
    res, study = _study(points=4, controllers=3, seeds=5)
    got, want = vd.pairs_frame(res, study), _per_cell_pairs(res, study)
    assert len(want) > 0
    pd.testing.assert_frame_equal(got, want)
    assert list(got["value"]) == list(want["value"])  # bit for bit


def test_a_study_with_the_baseline_alone_has_no_pairs() -> None:
    res, study = _study(points=3, controllers=1, seeds=4)
    assert vd.pairs_frame(res, study).empty and _per_cell_pairs(res, study).empty


def _scan(shown, values):
    """The sweep value a table cell holds, by scanning the sweep (the rule `labeler` keeps)."""
    for v in values:
        text = ", ".join(map(str, v)) if isinstance(v, list) else v
        same = False
        if isinstance(v, (int, float)):
            try:
                same = float(v) == float(shown)
            except (TypeError, ValueError):
                same = False
        if str(text) == str(shown) or same:
            return v
    return shown


def test_sweep_labels_by_lookup_equal_a_scan_of_the_sweep() -> None:
    sweeps = [
        [0.5, 1.0, 1.5, 2],
        [1, 2.0, "3", math.nan],
        [[0.0, 0.25, 0.0], [0.0, 0.5, 0.0]],
        ["a", "b", True],
    ]
    shown = [0.5, 1, "1.0", 2.0, "2", "3", 3, "nan", math.nan, "0.0, 0.25, 0.0", "b",
             True, 1.0, "x", None]  # fmt: skip
    for values in sweeps:
        lookup = study_display._SweepValues(values)
        for s in shown:
            got, want = lookup.value_of(s), _scan(s, values)
            assert type(got) is type(want) and str(got) == str(want), (values, s)
