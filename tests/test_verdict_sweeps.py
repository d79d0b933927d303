"""The verdict of a swept study: one ranking per sweep point, a line saying at which sweep points
the ranking changes (or that it does not), and a headline counting each controller's clear wins
and losses over the points; planted studies held as data, so every ratio is known."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from workbench.report import verdict as vd
from workbench.report.tables import Results

SWEEP = {"field": "drag_scale", "values": [0.5, 1.0, 2.0]}


def planted_sweep(factors: dict[str, list[float]], n: int = 6) -> tuple[Results, dict]:
    """One scenario swept over SWEEP's values; the controller "A" is the baseline, every other
    controller's rms_whole_x is A's times its factor at that sweep point, on every seed (y and
    z zero, so the 3-D RMS is it)."""
    rng = np.random.default_rng(21)
    labels = ["A", *factors]
    cells, rows, grid = [], [], []
    for point in range(len(SWEEP["values"])):
        base = rng.uniform(0.5, 2.0, n)
        for k, label in enumerate(labels):
            f = 1.0 if label == "A" else factors[label][point]
            # a factor of 1 is the baseline's own numbers: identical on every seed
            jitter = 1.0 if f == 1.0 else 1 + rng.uniform(-0.005, 0.005, n)
            ids = [f"{label}-{point}-{s}" for s in range(n)]
            labels_k = {"scenario": "s", "drag_scale": SWEEP["values"][point], "controller": label}
            cells.append({"labels": labels_k, "run_ids": ids, "seeds": list(range(n)),
                          "scenario_digest": f"d{point}", "spec_key": label})  # fmt: skip
            grid.append({"cell": len(grid), "point": point, "scenario": 0, "controller": k})
            for s, v in enumerate(f * base * jitter):
                rows.append({"run_id": ids[s], "seed": s, "status": "ok", "rms_whole_x": v,
                             "rms_whole_y": 0.0, "rms_whole_z": 0.0})  # fmt: skip
    manifest = {"experiments": [{"name": "study_swept", "cells": cells}]}
    meta = {"baseline": "A", "baseline_index": 0, "metrics": ["rms_whole"],
            "seeds": list(range(n)), "scenarios": ["s"], "controllers": labels,
            "sweeps": [SWEEP], "grid": grid}  # fmt: skip
    study = {"name": "swept", "experiments": ["study_swept"], "meta": meta}
    return Results(manifest, pd.DataFrame(rows), None), study


def test_one_ranking_per_sweep_point_and_where_it_changes():
    # B is best at drag x0.5 and x1, C at x2: the ranking changes once, at drag_scale = 2
    res, study = planted_sweep({"B": [0.8, 0.8, 0.9], "C": [0.9, 0.9, 0.7]})
    table = vd.verdict_table(res, study)
    assert len(table) == 2 * 3  # two comparisons at each of the three points
    per_point = {g["sweep_point"].iloc[0]: vd.ranking(g) for _, g in table.groupby("point")}
    assert per_point == {
        "drag_scale = 0.5": ["B", "C", "A"],
        "drag_scale = 1": ["B", "C", "A"],
        "drag_scale = 2": ["C", "B", "A"],
    }
    (line,) = vd.ranking_lines(table, study)
    title = table["title"].iloc[0]
    assert line == (
        f"{title}: ranking B < C < A at drag_scale = 0.5; it changes at drag_scale = 2: C < B < A."
    )
    for r in table.itertuples():  # each sentence names its sweep point
        assert f"at {r.sweep_point}" in r.sentence and r.verdict == "clearly lower"


def test_a_ranking_that_holds_at_every_point_says_so():
    res, study = planted_sweep({"B": [0.8, 0.85, 0.9], "C": [1.2, 1.1, 1.3]})
    table = vd.verdict_table(res, study)
    (line,) = vd.ranking_lines(table, study)
    title = table["title"].iloc[0]
    assert line == f"{title}: ranking B < A < C at drag_scale = 0.5, the same at every sweep point."


def test_the_headline_counts_clear_wins_and_losses_over_the_points():
    # C: clearly worse at x0.5, identical to A at x1 (no clear difference), clearly better at x2
    res, study = planted_sweep({"B": [0.8, 0.8, 0.8], "C": [1.2, 1.0, 0.7]})
    table = vd.verdict_table(res, study)
    c = table[table["controller"] == "C"].set_index("sweep_point")["verdict"].to_dict()
    assert c == {
        "drag_scale = 0.5": "clearly higher",
        "drag_scale = 1": "no clear difference",
        "drag_scale = 2": "clearly lower",
    }
    (line,) = vd.headline(table, study)
    title = table["title"].iloc[0]
    assert line.startswith(f"{title} against A, over 3 scenario x sweep points: ")
    assert "B clearly better in 3, clearly worse in 0 of 3" in line
    assert "C clearly better in 1, clearly worse in 1 of 3" in line


@pytest.mark.parametrize("factor", [0.8, 1.25])
def test_the_family_is_every_comparison_of_the_metric(factor):
    """Holm's correction runs over all comparisons of one metric across the sweep points."""
    res, study = planted_sweep({"B": [factor] * 3, "C": [factor] * 3})
    table = vd.verdict_table(res, study)
    assert (table["family"] == 6).all()
    assert "over 6 comparisons" in table["sentence"].iloc[0]
