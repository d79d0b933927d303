"""The timing pass times distinct seeds of a cell: every report shows the mean per decision
step and per simulated second with the interval over those seeds (`intervals.mean_interval`),
a study the paired ratio to the baseline over the same seeds (`intervals.paired_log_ratio`),
and a timing document written before the per-seed entries still renders, saying the interval
is unavailable."""

from __future__ import annotations

import math
import shutil
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

import workbench.cli.compare as compare_cli
from workbench.cli.main import main
from workbench.report import intervals
from workbench.report.timing_seeds import NO_ENTRIES
from workbench.sim.registry import ControllerSpec, controller_entries
from workbench.sim.scenario import builtin_scenario
from workbench.study import timing
from workbench.study.base import Study
from workbench.study.experiments import Cell, Experiment
from workbench.study.results import ResultStore
from workbench.study.timing import TimedCell, time_cell
from workbench.study.timing_seeds import seed_entries, timed_seeds

STUDY = """
title = "timing over seeds"
seeds = 3
metrics = ["rms_steady", "step_time"]
baseline = "TDC"
[[scenario]]
label = "case 1"
base = "paper-case1"
duration = 1.0
steady_start = 0.5
[[controller]]
label = "TDC"
name = "tdc"
[[controller]]
label = "linear"
name = "linear"
"""


def _short():
    return builtin_scenario("paper-case1").with_(duration=0.5, steady_start=0.25)


def test_the_timed_runs_are_distinct_seeds_of_the_cell(monkeypatch) -> None:
    used: list[int] = []
    real = timing.run

    def spy(scenario, controller, seed, **kwargs):
        used.append(seed)
        return real(scenario, controller, seed=seed, **kwargs)

    monkeypatch.setattr(timing, "run", spy)
    sc = _short()
    cell = TimedCell(sc, ControllerSpec("tdc"), 4, "r4", (4, 7, 9, 11), ("r4", "r7", "r9", "r11"))
    row = time_cell(cell, controller_entries(), reps=3)
    assert row["status"] == "ok"
    assert used == [4, 4, 7, 9]  # the warm-up on the first seed, then one timed run per seed
    assert row["seeds"] == [4, 7, 9] and [e["seed"] for e in row["per_seed"]] == [4, 7, 9]
    assert all(e["runs"] == 1 for e in row["per_seed"])
    # one entry per seed, the per-rep lists of the same runs
    per_s = [e["per_sim_s_ms"] for e in row["per_seed"]]
    assert per_s == pytest.approx(row["rep_per_sim_s_ms"], rel=1e-12)
    steps = [e["decision_step_us"] for e in row["per_seed"]]
    assert steps == pytest.approx(row["rep_wall_mean_us"], rel=1e-12)


def test_a_seed_whose_run_did_not_finish_ok_is_not_replayed_and_few_seeds_cycle() -> None:
    ids = ("a", "b", "c", "d")
    recorded = {"b": {"status": "failed"}, "c": {"status": "diverged"}, "a": {"status": "ok"}}
    assert timed_seeds((0, 1, 2, 3), ids, 2, recorded) == [(0, "a"), (3, "d")]
    assert timed_seeds((0, 1, 2, 3), ids, 3, recorded) == [(0, "a"), (3, "d"), (0, "a")]
    # nothing usable: the first seed, as before (a failed one is then not timed at all)
    assert timed_seeds((1,), ("b",), 2, recorded) == [(1, "b"), (1, "b")]
    row = time_cell(TimedCell(_short(), ControllerSpec("tdc"), 1, "b"), {}, 2, None, recorded)
    assert row["status"] == "failed" and "not timed" in row["reason"]


class _Watch:
    def __init__(self, wall: list[int]) -> None:
        self.wall_ns, self.cpu_ns = wall, [w // 2 for w in wall]


def test_a_seed_timed_twice_has_one_entry_the_mean_of_its_runs() -> None:
    a, b = _Watch([1000, 10, 10, 3000, 10, 10]), _Watch([3000, 30, 30, 5000, 30, 30])
    entries = seed_entries([(None, a), (None, b)], [5, 5], period=3, duration=2.0)
    assert len(entries) == 1 and entries[0]["seed"] == 5 and entries[0]["runs"] == 2
    assert entries[0]["decision_step_us"] == pytest.approx(np.mean([2.0, 4.0]))
    # per simulated second: decisions plus holds, over the duration (ms per s)
    assert entries[0]["per_sim_s_ms"] == pytest.approx(np.mean([4040, 8120]) / 1e6 / 2.0)
    assert entries[0]["hold_per_sim_s_ms"] == pytest.approx(np.mean([40, 120]) / 1e6 / 2.0)


@pytest.fixture(scope="module")
def study_out(tmp_path_factory) -> Path:
    root = tmp_path_factory.mktemp("timing_seeds")
    path = root / "study.toml"
    path.write_text(STUDY)
    out = root / "out"
    assert main(["study", str(path), "--out", str(out), "--jobs", "1", "--timing-reps", "3"]) == 0
    return out


def _rows_by_label(out: Path) -> dict[str, dict]:
    return {r["label"]: r for r in ResultStore(out).read_timing()["rows"]}


def _values(row: dict, key: str) -> dict[int, float]:
    return {e["seed"]: e[key] for e in row["per_seed"]}


def test_a_studys_intervals_and_paired_ratios_are_over_the_timed_seeds(study_out: Path) -> None:
    rows = _rows_by_label(study_out)
    assert rows["TDC"]["seeds"] == rows["linear"]["seeds"] == [0, 1, 2]
    table = pd.read_csv(study_out / "tables" / "study_timing.csv").set_index("controller")
    for prefix, key in (("decision", "decision_step_us"), ("per_sim_s", "per_sim_s_ms")):
        for label, row in rows.items():
            want = intervals.mean_interval(list(_values(row, key).values()), positive=True)
            got = [table.loc[label, f"{prefix}_seed_{s}"] for s in ("mean", "lo", "hi")]
            assert got == pytest.approx(want, rel=1e-12) and 0 < got[1] < got[0] < got[2]
        ours, base = _values(rows["linear"], key), _values(rows["TDC"], key)
        pair = intervals.paired_log_ratio(
            [ours[s] for s in (0, 1, 2)], [base[s] for s in (0, 1, 2)]
        )
        got = [table.loc["linear", f"{prefix}_paired{s}"] for s in ("", "_lo", "_hi")]
        assert got == pytest.approx([pair.estimate, pair.lo, pair.hi], rel=1e-12)
        assert table.loc["linear", f"{prefix}_paired_pairs"] == 3
    md = (study_out / "tables" / "study_timing.md").read_text()
    assert "95% CI over timed seeds" in md and NO_ENTRIES not in md


def _strip_seed_entries(out: Path) -> None:
    """The timing document as the pass wrote it before it kept per-seed entries."""
    store = ResultStore(out)
    doc = store.read_timing()
    for row in doc["rows"]:
        row.pop("per_seed", None)
        row.pop("seeds", None)
    doc["meta"]["seed"] = "the first seed of each cell"
    store.write_timing(doc)


def test_a_studys_old_timing_document_renders_saying_the_interval_is_unavailable(
    study_out: Path, tmp_path: Path
) -> None:
    out = tmp_path / "old"
    shutil.copytree(study_out, out)
    _strip_seed_entries(out)
    assert main(["report", "--out", str(out)]) == 0
    md = (out / "tables" / "study_timing.md").read_text()
    assert NO_ENTRIES in md and "range over reps" in md and "unpaired" in md
    table = pd.read_csv(out / "tables" / "study_timing.csv")
    assert table["per_sim_s_ms"].gt(0).all()  # the median it showed before, still shown
    assert table["decision_seed_lo"].isna().all()
    assert NO_ENTRIES in (out / "index.html").read_text()


def tiny_studies(plan) -> list[Study]:
    sc = plan.scenario("paper-case1").with_(duration=1.0, steady_start=0.5)
    cells = (Cell({"controller": "TDC"}, sc, plan.spec("tdc", "TDC", estimator="raw"), plan.seeds),)
    exps = (Experiment("timed", "Per-step time", "test", "step_time", cells),)
    return [Study("paper", "tiny", "paper", exps)]


def test_the_compares_step_time_table_has_the_interval_over_seeds_and_reads_an_old_document(
    tmp_path: Path,
) -> None:
    out = tmp_path / "compare"
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(compare_cli, "compare_studies", tiny_studies)
        argv = ["compare", "--seeds", "3", "--out", str(out), "--jobs", "1"]
        assert main([*argv, "--timing-reps", "3"]) == 0
    (row,) = ResultStore(out).read_timing()["rows"]
    assert row["seeds"] == [0, 1, 2]
    shown = pd.read_csv(out / "tables" / "timed.csv").iloc[0]
    for prefix, key in (("decision", "decision_step_us"), ("per_sim_s", "per_sim_s_ms")):
        want = intervals.mean_interval(list(_values(row, key).values()), positive=True)
        got = [shown[f"{prefix}_seed_{s}"] for s in ("mean", "lo", "hi")]
        assert got == pytest.approx(want, rel=1e-12)
    assert "95% CI over timed seeds" in (out / "tables" / "timed.md").read_text()
    _strip_seed_entries(out)
    assert main(["report", "--out", str(out)]) == 0
    md = (out / "tables" / "timed.md").read_text()
    assert NO_ENTRIES in md
    shown = pd.read_csv(out / "tables" / "timed.csv").iloc[0]
    assert shown["wall_mean_us"] > 0 and math.isnan(shown["decision_seed_mean"])


def test_an_output_directory_written_before_the_per_seed_entries_still_renders(
    tmp_path: Path,
) -> None:
    """The old layout's directory (a timing document with neither per-seed entries nor the
    per-second fields): its compute-time table renders, saying the interval is unavailable."""
    out = tmp_path / "old"
    shutil.copytree(Path(__file__).parent / "data" / "old_format", out)
    assert main(["report", "--out", str(out)]) == 0
    (row,) = ResultStore(out).read_timing()["rows"]
    assert "per_seed" not in row
    md = (out / "tables" / "study_timing.md").read_text()
    assert NO_ENTRIES in md and "unpaired" in md
    table = pd.read_csv(out / "tables" / "study_timing.csv")
    assert table["wall_mean_us"].item() == pytest.approx(row["wall_mean_us"])
    assert (table["decision_seeds"] == 0).all() and table["decision_seed_mean"].isna().all()
