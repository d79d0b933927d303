"""The study's summary tables read: the best value per column marked within its scenario and
sweep point (lower or higher is better as the metric declares), a combined 3-D column heading
the table with the per-axis columns folded, units in the headers, swept tuples as component and
unit, and no `[95% CI]` with one seed."""

from __future__ import annotations

import pandas as pd

from workbench.report import study_display
from workbench.report.study_display import Column

LABELS = ["scenario", "current", "controller"]


def study(seeds: list[int], sweeps: bool = True) -> dict:
    sweep = [{"field": "current", "values": [[0.0, 0.0, 0.0], [0.0, 0.25, 0.0]]}]
    return {"meta": {"seeds": seeds, "sweeps": sweep if sweeps else []}}


def table() -> pd.DataFrame:
    rows = []
    means = {  # (point, controller) -> (rms_x, rms_3d, share)
        (0, "A"): (0.2, 1.0, 0.5),
        (0, "B"): (0.1, 2.0, 0.9),
        (1, "A"): (0.3, 3.0, 0.1),
        (1, "B"): (0.3, 1.5, 0.2),
    }
    for (point, ctrl), values in means.items():
        row = {"scenario": "s", "current": ["0.0, 0.0, 0.0", "0.0, 0.25, 0.0"][point],
               "controller": ctrl, "status": "2/2 ok"}  # fmt: skip
        for name, v in zip(("rms_x", "rms_3d", "share"), values, strict=True):
            row.update({f"{name}_mean": v, f"{name}_lo": v * 0.5, f"{name}_hi": v * 2})
        rows.append(row)
    return pd.DataFrame(rows)


COLUMNS = [Column("rms_x", "m"), Column("rms_3d", "m"), Column("share", "", False)]


def test_best_per_column_within_each_sweep_point() -> None:
    marks = study_display.best_marks(table(), COLUMNS, ["scenario", "current"])
    # lower is better: point 0 -> B (x), A (3d); point 1 ties on x (both), B on 3d
    assert {(i, c) for i, c in marks if c == "rms_x"} == {(1, "rms_x"), (2, "rms_x"), (3, "rms_x")}
    assert {(i, c) for i, c in marks if c == "rms_3d"} == {(0, "rms_3d"), (3, "rms_3d")}
    # higher is better for "share"
    assert {(i, c) for i, c in marks if c == "share"} == {(1, "share"), (3, "share")}


def test_one_row_per_group_marks_nothing() -> None:
    assert (
        study_display.best_marks(table(), COLUMNS, ["scenario", "current", "controller"]) == set()
    )


def test_headline_has_the_combined_column_and_folds_the_axes() -> None:
    cols = [Column(f"rms_steady_{a}", "m") for a in "xyz"] + [Column("rms_steady_3d", "m")]
    cols.append(Column("max_err_x", "m"))
    assert [c.name for c in study_display.headline(cols)] == ["rms_steady_3d", "max_err_x"]


def test_headers_units_marks_and_swept_values() -> None:
    (head, rows), (all_head, all_rows), note = study_display.summary_tables(
        table(), study([0, 1]), LABELS, COLUMNS
    )
    assert head[:3] == ["scenario", "current y (m/s)", "controller"]
    assert "rms_x (m), mean [95% CI]" in all_head and "rms_3d (m), mean [95% CI]" in head
    assert [r[1] for r in rows] == ["0", "0", "0.25", "0.25"]
    assert rows[0][head.index("rms_3d (m), mean [95% CI]")].endswith(study_display.BEST)
    assert not rows[1][head.index("rms_3d (m), mean [95% CI]")].endswith(study_display.BEST)
    assert "higher is better for share" in note and "sweep point" in note


def test_one_seed_says_mean_without_an_interval() -> None:
    (head, _), _, _ = study_display.summary_tables(table(), study([0]), LABELS, COLUMNS)
    assert "rms_3d (m), mean" in head and not any("CI" in h for h in head)


def test_a_reason_replaces_the_value() -> None:
    t = table()
    t["rms_3d_reason"] = ["", "my_metric: raised ValueError", "", ""]
    (head, rows), _, _ = study_display.summary_tables(t, study([0, 1]), LABELS, COLUMNS)
    assert rows[1][head.index("rms_3d (m), mean [95% CI]")] == "my_metric: raised ValueError"
