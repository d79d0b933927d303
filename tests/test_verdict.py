"""The verdict at the top of a study report: its numbers against an independent computation
from data/runs.csv and scipy.stats, planted studies (a controller 10 % better on every seed,
two identical controllers), and each warning on a study built to trigger it, silent on the
paper's cells where it does not apply."""

from __future__ import annotations

import math
from html.parser import HTMLParser
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from scipy import stats

from tests.helpers.study_files import SMALL
from workbench.cli.main import main
from workbench.report import intervals
from workbench.report import verdict as vd
from workbench.report import verdict_stats as vs
from workbench.report.tables import Results

ROOT = Path(__file__).resolve().parents[1]
HELPERS = ROOT / "tests" / "helpers"
AXES = ("x", "y", "z")

# the paper's case 1 with the paper's TDC and linear law, shortened; "TDC copy" is the same
# controller under another label (its runs are the baseline's)
PAPER = """
title = "paper cells"
seeds = 5
baseline = "TDC"
[[scenario]]
label = "case 1"
base = "paper-case1"
duration = 30.0
steady_start = 10.0
[[controller]]
label = "TDC"
name = "tdc"
[[controller]]
label = "Linear (PD)"
name = "linear"
[[controller]]
label = "TDC copy"
name = "tdc"
"""

# 4 s of case 1: TDC and EnKF-TDE cannot be told apart in so short a run
SHORT = SMALL.replace('title = "small"', 'title = "short"')


class Blocks(HTMLParser):
    """The text inside the elements with id "verdict" and "warnings"."""

    def __init__(self) -> None:
        super().__init__()
        self.inside: list[str | None] = []
        self.text: dict[str, list[str]] = {
            "verdict": [],
            "verdict-details": [],
            "warnings": [],
            "forest-plot": [],
        }
        self.order: list[str] = []

    def handle_starttag(self, tag, attrs):
        a = dict(attrs)
        if a.get("id") in self.text:
            self.order.append(a["id"])
        if tag == "img":
            self.order.append(f"img:{a.get('src')}")
        if tag in ("div", "figure"):
            self.inside.append(a.get("id") if a.get("id") in self.text else None)

    def handle_endtag(self, tag):
        if tag in ("div", "figure") and self.inside:
            self.inside.pop()

    def handle_data(self, data):
        for key in {k for k in self.inside if k}:
            self.text[key].append(data)


def page(out: Path) -> Blocks:
    p = Blocks()
    p.feed((out / "index.html").read_text())
    return p


def text_of(out: Path, key: str) -> str:
    return " ".join(" ".join(page(out).text[key]).split())


def verdict_text(out: Path) -> str:
    """The verdict's headline and its details (the ranking and one sentence per comparison)."""
    return text_of(out, "verdict") + " " + text_of(out, "verdict-details")


def run_study(tmp_path: Path, text: str, name: str, code: int = 0) -> Path:
    path = tmp_path / f"{name}.toml"
    path.write_text(text)
    out = tmp_path / f"{name}.out"
    assert main(["study", str(path), "--jobs", "1", "--out", str(out)]) == code
    return out


@pytest.fixture(scope="module")
def paper(tmp_path_factory) -> Path:
    return run_study(tmp_path_factory.mktemp("paper"), PAPER, "paper")


@pytest.fixture(scope="module")
def short(tmp_path_factory) -> Path:
    return run_study(tmp_path_factory.mktemp("short"), SHORT, "short")


# --- the numbers ----------------------------------------------------------------------------------


def three_d(runs: pd.DataFrame, metric: str) -> np.ndarray:
    if metric == "max_err":
        return runs[[f"max_err_{a}" for a in AXES]].abs().max(axis=1).to_numpy(float)
    per_axis = metric.removesuffix("_3d")  # rms_whole_3d: the 3-D norm of rms_whole_<axis>
    cols = [f"{per_axis}_{a}" for a in AXES]
    return np.sqrt((runs[cols].astype(float) ** 2).sum(axis=1)).to_numpy()


def independent(runs: pd.DataFrame, row: pd.Series) -> tuple[np.ndarray, np.ndarray]:
    """The paired values of one comparison, found in runs.csv by digest, spec key and seed."""
    ok = runs[(runs["status"] == "ok") & (runs["scenario_digest"] == row["scenario_digest"])]
    a = ok[ok["spec_key"] == row["spec_key"]].drop_duplicates("seed").set_index("seed")
    b = ok[ok["spec_key"] == row["baseline_spec_key"]].drop_duplicates("seed").set_index("seed")
    seeds = sorted(set(a.index) & set(b.index))
    return three_d(a.loc[seeds], row["metric"]), three_d(b.loc[seeds], row["metric"])


@pytest.mark.parametrize("which", ["paper", "short"])
def test_ratios_counts_and_tests_equal_an_independent_computation(which, request):
    out = request.getfixturevalue(which)
    table = pd.read_csv(out / "tables" / "study_verdict.csv")
    runs = pd.read_csv(out / "data" / "runs.csv")
    assert len(table) == 2 * (3 if which == "paper" else 2) - 2  # 2 metrics x comparisons
    for _, row in table.iterrows():
        a, b = independent(runs, row)
        assert row["pairs"] == len(a) > 1
        assert row["wins"] == int(np.sum(a < b)) and row["scale"] == "ratio"
        logs = np.log(a) - np.log(b)
        assert row["estimate"] == pytest.approx(math.exp(logs.mean()), rel=1e-12)
        half = stats.t.ppf(0.975, len(a) - 1) * logs.std(ddof=1) / math.sqrt(len(a))
        if logs.std() > 0:
            assert row["lo"] == pytest.approx(math.exp(logs.mean() - half), rel=1e-9)
            assert row["hi"] == pytest.approx(math.exp(logs.mean() + half), rel=1e-9)
            expected = stats.ttest_rel(np.log(a), np.log(b)).pvalue
            assert row["p"] == pytest.approx(expected, rel=1e-9)
        else:
            assert row["p"] == 1.0 and row["estimate"] == 1.0  # the copy: identical runs
    for _, group in table.groupby("metric"):
        assert group["p_holm"].to_numpy() == pytest.approx(hand_holm(group["p"].to_numpy()))


def hand_holm(p: np.ndarray) -> np.ndarray:
    """Holm by hand: sort, multiply the i-th smallest by (m - i), keep the running maximum."""
    order = np.argsort(p)
    adjusted = np.empty(len(p))
    running = 0.0
    for i, k in enumerate(order):
        running = max(running, min(1.0, (len(p) - i) * p[k]))
        adjusted[k] = running
    return adjusted


def test_holm_equals_the_hand_computation_on_many_p_values():
    rng = np.random.default_rng(5)
    p = rng.uniform(0, 0.2, 12)
    assert vs.holm(p.tolist()) == pytest.approx(hand_holm(p).tolist(), rel=1e-15)
    with_nan = [0.01, math.nan, 0.04]
    got = vs.holm(with_nan)
    assert math.isnan(got[1]) and got[0] == pytest.approx(0.02) and got[2] == pytest.approx(0.04)


def test_the_paired_test_equals_scipy_on_noisy_pairs():
    rng = np.random.default_rng(7)
    b = rng.uniform(0.5, 2.0, 9)
    a = b * rng.lognormal(-0.05, 0.1, 9)
    got = intervals.paired(a, b, positive=True)
    assert got.p_value == pytest.approx(stats.ttest_rel(np.log(a), np.log(b)).pvalue, rel=1e-10)
    assert got.n == 9 and got.n_better == int(np.sum(a < b))
    mean, sd = vd.effect(a, b, positive=True)
    assert (mean, sd) == pytest.approx((np.log(a / b).mean(), np.log(a / b).std(ddof=1)))


def test_seeds_needed_reaches_the_power_and_one_less_does_not():
    n = vs.seeds_needed(0.05, 0.2, 3)
    assert n is not None and 2 < n < vs.MAX_SEEDS_NEEDED
    alpha = vs.ALPHA / 3
    assert vs.power(0.25, n, alpha) >= vs.POWER > vs.power(0.25, n - 1, alpha)
    # the noncentral-t power against a simulation of the test (seeded)
    rng = np.random.default_rng(3)
    draws = rng.normal(0.05, 0.2, (4000, n))
    t = draws.mean(axis=1) / (draws.std(axis=1, ddof=1) / math.sqrt(n))
    hit = np.mean(np.abs(t) > stats.t.ppf(1 - alpha / 2, n - 1))
    assert hit == pytest.approx(vs.power(0.25, n, alpha), abs=0.03)
    assert vs.seeds_needed(0.0, 0.2, 3) is None and vs.seeds_needed(0.1, 0.0, 3) is None


# --- planted studies ------------------------------------------------------------------------------


def planted(values: dict[str, np.ndarray]) -> tuple[Results, dict]:
    """A study held as data: one scenario, the controllers of `values` (the first is the
    baseline), each run's rms_whole_x the given value (y and z zero, so the 3-D RMS is it)."""
    labels = list(values)
    n = len(next(iter(values.values())))
    cells, rows, grid = [], [], []
    for k, label in enumerate(labels):
        ids = [f"{label}-{s}" for s in range(n)]
        labels_k = {"scenario": "s", "controller": label}
        cells.append({"labels": labels_k, "run_ids": ids, "seeds": list(range(n)),
                      "scenario_digest": "d", "spec_key": label})  # fmt: skip
        grid.append({"cell": k, "point": 0, "scenario": 0, "controller": k})
        for s, v in enumerate(values[label]):
            rows.append({"run_id": ids[s], "seed": s, "status": "ok", "rms_whole_x": v,
                         "rms_whole_y": 0.0, "rms_whole_z": 0.0})  # fmt: skip
    manifest = {"experiments": [{"name": "study_planted", "cells": cells}]}
    meta = {"baseline": labels[0], "baseline_index": 0, "metrics": ["rms_whole"],
            "seeds": list(range(n)), "scenarios": ["s"], "controllers": labels, "sweeps": [],
            "grid": grid}  # fmt: skip
    study = {"name": "planted", "experiments": ["study_planted"], "meta": meta}
    return Results(manifest, pd.DataFrame(rows), None), study


def test_a_controller_ten_percent_better_on_every_seed_is_clearly_better():
    rng = np.random.default_rng(11)
    base = rng.uniform(0.5, 2.0, 5)
    jitter = 1 + rng.uniform(-0.01, 0.01, 5)
    res, study = planted({"A": base, "B": 0.9 * base * jitter, "exact": 0.9 * base})
    table = vd.verdict_table(res, study)
    for label in ("B", "exact"):
        row = table[table["controller"] == label].iloc[0]
        assert row["verdict"] == "clearly lower" and row["wins"] == 5
        assert row["estimate"] == pytest.approx(0.9, rel=0.01)
        assert "clearly lower at 5 seeds" in row["sentence"] and "Holm" in row["sentence"]
    assert vd.ranking(table) in (["exact", "B", "A"], ["B", "exact", "A"])


def test_a_small_noisy_difference_asks_for_more_seeds():
    rng = np.random.default_rng(12)
    base = rng.uniform(0.5, 2.0, 4)
    res, study = planted({"A": base, "B": base * rng.lognormal(-0.03, 0.1, 4)})
    row = vd.verdict_table(res, study).iloc[0]
    assert row["verdict"] == "no clear difference"
    assert row["seeds_needed"] > 4
    assert f"would need about {row['seeds_needed']} seeds" in row["sentence"]


def test_two_identical_controllers_show_no_clear_difference(paper):
    text = verdict_text(paper)
    assert "TDC copy vs TDC" in text
    assert "no clear difference: identical on every seed" in text
    assert "Linear (PD) vs TDC" in text and "clearly higher at 5 seeds" in text


def test_the_verdict_and_the_forest_plot_open_the_report(paper):
    p = page(paper)
    first = [x for x in p.order if x in p.text or x.startswith("img:")]
    assert first[:4] == ["verdict", "forest-plot", "img:figures/forest.svg", "verdict-details"]
    assert (paper / "figures" / "forest.svg").is_file()
    headline = text_of(paper, "verdict")  # one line per metric, ranked, each with its verdict
    assert "rms_whole_3d (m), ratio to TDC (lower is better): TDC copy 1 [1, 1]" in headline
    assert "Linear (PD)" in headline and "(clearly higher)" in headline


# --- warnings -------------------------------------------------------------------------------------


def test_no_warning_on_the_paper_cells(paper):
    assert page(paper).text["warnings"] == []
    assert 'id="warnings"' not in (paper / "index.html").read_text()


def test_the_hidden_reference_is_not_a_compared_controller(paper):
    summary = pd.read_csv(paper / "tables" / "study_summary.csv")
    assert "zero force (reference)" not in set(summary["controller"])
    runs = pd.read_csv(paper / "data" / "runs.csv")
    assert (runs["controller"] == "zero_force").sum() == 5  # once per scenario and seed
    assert "zero force" not in verdict_text(paper)


def test_saturation_warns(tmp_path):
    text = PAPER.replace('title = "paper cells"', 'title = "weak"\ntau_max = 2.0')
    out = run_study(tmp_path, text.replace("seeds = 5", "seeds = 2"), "weak")
    warnings = text_of(out, "warnings")
    assert "TDC was at the thrust limit on" in warnings and "raise tau_max" in warnings


def test_failed_runs_warn_with_where(tmp_path):
    faulty = HELPERS / "faulty_controllers.py"
    text = SHORT.replace("seeds = 3", "seeds = 2") + (
        f'[[controller]]\nlabel = "raises"\nname = "{faulty}:RaiseAtStep"\n'
    )
    out = run_study(tmp_path, text, "raises", code=1)
    warnings = text_of(out, "warnings")
    assert "2 runs failed: raises (seeds 0, 1)" in warnings and "check-controller" in warnings


def test_a_controller_no_better_than_zero_force_warns(tmp_path):
    text = SHORT.replace("seeds = 3", "seeds = 2") + (
        f'[[controller]]\nlabel = "push"\nname = "{HELPERS / "verdict_controllers.py"}:PushAway"\n'
    )
    out = run_study(tmp_path, text, "push")
    warnings = text_of(out, "warnings")
    (line,) = [w for w in warnings.split("Warning: ") if "holding zero force" in w]
    assert line.startswith("No better than holding zero force on rms_whole_3d: push (its cell")
    assert "TDC (" not in line and "EnKF (" not in line


def test_too_wide_and_noise_floor_warn_on_a_short_run(short):
    warnings = text_of(short, "warnings")
    assert "Errors at the noise floor on rms_whole_3d" in warnings
    assert "lower the measurement noise" in warnings.lower()


def test_too_wide_warns_with_the_seeds_the_power_estimate_asks_for():
    base = np.array([1.0, 1.5, 2.0])  # B is 18 % lower on average, but not on every seed
    res, study = planted({"A": base, "B": base * np.array([0.7, 1.05, 0.8])})
    from workbench.report.study_warnings import too_wide

    table = vd.verdict_table(res, study)
    (line,) = too_wide(table, 3)
    assert "Intervals too wide to rank" in line
    assert f"about {int(table['seeds_needed'].iloc[0])} seeds" in line
    assert too_wide(table.assign(effect=0.0), 3) == []
    assert "One seed per cell" in too_wide(table, 1)[0]


# --- the compare report's grids -------------------------------------------------------------------


def test_a_beyond_grid_gets_its_verdict_against_tdc(tmp_path):
    from workbench.report.beyond_verdict import grid_study
    from workbench.report.blocks import Writer
    from workbench.report.sections import beyond_section
    from workbench.study import beyond_grids
    from workbench.study.experiment_manifest import cell_run_ids, experiment_to_dict
    from workbench.study.experiments import Plan

    exps = beyond_grids.experiments(Plan(seeds=(0, 1, 2, 3)))
    base = {s: 0.5 + 0.1 * s for s in range(4)}  # TDC's steady RMS per seed, every cell
    factor = {beyond_grids.KF: 0.9, beyond_grids.LINEAR: 3.0}  # the others equal TDC
    rows = []
    for exp in exps:
        for cell in exp.cells:
            if cell.unavailable:
                continue
            f = factor.get(cell.labels["controller"], 1.0)
            for seed, rid in zip(cell.seeds, cell_run_ids(cell, "v"), strict=True):
                value = f * base[seed] / math.sqrt(3)  # the same on every axis
                axes = {f"rms_{k}_{a}": value for k in ("whole", "steady") for a in AXES}
                extra = {"effort": 100.0, "saturation": 0.0, "duration": 100.0}
                rows.append({"run_id": rid, "seed": seed, "status": "ok", **axes, **extra})
    frame = pd.DataFrame(rows).drop_duplicates("run_id")
    manifest = {"experiments": [experiment_to_dict(e, "v") for e in exps]}
    res = Results(manifest, frame, None)
    grid = grid_study(res.experiment("beyond_uncertainty"))
    assert grid is not None and grid["meta"]["baseline"] == beyond_grids.TDC
    assert grid_study(res.experiment("beyond_trusting")) is None  # no TDC in that grid
    table = vd.verdict_table(res, grid)
    kf = table[table["controller"] == beyond_grids.KF]
    assert (kf["verdict"] == "clearly lower").all() and kf["estimate"].to_numpy() == (
        pytest.approx(0.9)
    )
    assert (table[table["controller"] == beyond_grids.LINEAR]["verdict"] == "clearly higher").all()
    same = table[table["controller"] == beyond_grids.ENKF]
    assert (same["verdict"] == "no clear difference").all()
    study = {"experiments": [e.name for e in exps]}
    (section,) = beyond_section.render(res, Writer(tmp_path), study)
    ids = [b.get("id") for b in section["blocks"]]
    assert "verdict-beyond_uncertainty" in ids and "forest-plot-beyond_uncertainty" in ids
    assert "verdict-beyond_trusting" not in ids
    assert (tmp_path / "figures" / "beyond_uncertainty_forest.svg").is_file()
