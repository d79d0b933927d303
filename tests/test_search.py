"""Ask by search: tune finds a planted optimum and confirms it on held-out seeds; stress finds
a planted failure region and writes a scenario file that reproduces it; assert_bounded; the
same sampler seed gives the same trials."""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest

from tests.helpers.search_cases import HOLD, LIMITED, STRESS_SPACE, stress_study, tune_study
from tests.helpers.search_controllers import FAILURE_LIMIT, OPTIMUM, shift, surge_drag
from workbench.cli.main import main
from workbench.report.search_tables import heldout_table
from workbench.report.tables import Results
from workbench.study.search.api import run_search
from workbench.testing import assert_bounded

TOLERANCE = 0.1  # each option within 0.1 of the optimum after 30 trials on [0, 1]^2


@pytest.fixture(scope="module")
def tuned(tmp_path_factory):
    out = tmp_path_factory.mktemp("tune") / "report"
    run = run_search(tune_study(30), out=out)
    return run, out


def test_tune_finds_the_planted_optimum_within_budget(tuned):
    run, _ = tuned
    (c,) = run.study.meta["controllers"]
    best = c["best"]
    assert abs(best["point"]["a"] - OPTIMUM[0]) <= TOLERANCE
    assert abs(best["point"]["b"] - OPTIMUM[1]) <= TOLERANCE
    # the value is the planted function (steady error = the shift), up to the tiny noise
    assert best["value"] == pytest.approx(shift(**best["point"]), abs=1e-3)
    assert len(run.study.meta["studies"][0]["history"]) == 30


def test_heldout_seeds_never_overlap_training_seeds(tuned):
    run, out = tuned
    meta = run.study.meta
    assert set(meta["seeds"]).isdisjoint(meta["heldout_seeds"])
    runs = pd.read_csv(out / "data" / "runs.csv")
    train = set(runs.loc[runs["phase"] == "train", "seed"])
    held = set(runs.loc[runs["phase"].str.startswith("heldout"), "seed"])
    assert train == set(meta["seeds"]) and held == set(meta["heldout_seeds"])
    assert train.isdisjoint(held)


def test_tuned_vs_default_on_heldout_equals_a_computation_from_the_rows(tuned):
    run, out = tuned
    res = Results.load(out)
    (study,) = [s for s in res.manifest["studies"] if s["section"] == "search"]
    table = heldout_table(res, study)
    runs = pd.read_csv(out / "data" / "runs.csv")
    # independently: rms_steady_x per held-out seed, tuned minus default, t-interval
    tuned_x = runs[runs["phase"] == "heldout-tuned"].set_index("seed")["rms_steady_x"]
    default_x = runs[runs["phase"] == "heldout-default"].set_index("seed")["rms_steady_x"]
    d = (tuned_x - default_x.loc[tuned_x.index]).to_numpy()
    from scipy import stats

    half = stats.t.ppf(0.975, len(d) - 1) * d.std(ddof=1) / math.sqrt(len(d))
    row = table.iloc[0]
    assert row["pairs"] == len(d) == 3 and row["tuned_better"] == 3
    ratio = np.log(tuned_x / default_x.loc[tuned_x.index]).to_numpy()
    assert row["ratio"] == pytest.approx(math.exp(ratio.mean()), rel=1e-12)
    assert row["diff_mean"] == pytest.approx(d.mean(), rel=1e-12)
    assert row["diff_lo"] == pytest.approx(d.mean() - half, rel=1e-9)
    assert row["diff_hi"] == pytest.approx(d.mean() + half, rel=1e-9)
    # the default (a = b = 0: shift 0.58) is worse than the tuned point on every seed
    assert (d < -0.4).all()


def test_every_trial_has_its_runs_in_runs_csv_with_its_number(tuned):
    run, out = tuned
    runs = pd.read_csv(out / "data" / "runs.csv")
    history = run.study.meta["studies"][0]["history"]
    counts = runs[runs["phase"] == "train"].groupby("trial").size()
    # a trial whose point repeats an earlier one shares its runs: at most 30 distinct
    assert set(counts.index) <= {h["trial"] for h in history}
    assert (counts == 2).all()


def test_the_report_names_the_sampler_and_its_seed_and_ranks_each_parameter(tuned):
    run, out = tuned
    spec = run.study.meta["search"]
    res = Results.load(out)
    settings = res.manifest["settings"]
    assert (settings["search_sampler"], settings["search_sampler_seed"]) == (
        spec["sampler"],
        spec["sampler_seed"],
    )
    from workbench.cli.main import main

    assert main(["report", "--out", str(out)]) == 0  # run_search keeps the data; render it
    html = (out / "index.html").read_text()
    assert f"sampler: {spec['sampler']}, seed {spec['sampler_seed']}" in html
    importance = run.study.meta["studies"][0]["importance"]
    assert set(importance) == {"a", "b"} and sum(importance.values()) == pytest.approx(1.0)
    assert "Parameter importance" in html


def test_same_sampler_seed_gives_identical_trials(tmp_path):
    def points(seed: int, name: str) -> list:
        run = run_search(tune_study(12, sampler_seed=seed), out=tmp_path / name)
        return [h["point"] for h in run.study.meta["studies"][0]["history"]]

    first, again, other = points(7, "a"), points(7, "b"), points(8, "c")
    assert first == again
    assert first != other


@pytest.fixture(scope="module")
def stressed(tmp_path_factory):
    out = tmp_path_factory.mktemp("stress") / "report"
    run = run_search(stress_study(30), out=out)
    return run, out


def test_stress_finds_the_planted_failure_region(stressed):
    run, _ = stressed
    meta = run.study.meta
    point = meta["worst"]["point"]
    assert meta["falsified"] is True
    assert point["drag_scale"] > 1.7 and point["current.x"] > 0.3
    assert surge_drag(point["drag_scale"], point["current.x"]) > FAILURE_LIMIT
    assert meta["status"] == "diverged"


def test_the_worst_case_toml_reproduces_the_failure(stressed):
    run, out = stressed
    from workbench.api import load_scenario, make_controller
    from workbench.api import run as run_one

    scenario = load_scenario(out / "data" / "worst_case.toml")
    assert scenario.drag_scale == run.study.meta["worst"]["point"]["drag_scale"]
    trace = run_one(scenario, make_controller(LIMITED), seed=scenario.seed)
    assert trace.status == "diverged"
    metrics = trace.metrics()
    worst = max(metrics[f"max_err_steady_{a}"] for a in "xyz")
    assert worst > 0.5


def test_assert_bounded_passes_on_a_bounded_controller():
    worst = assert_bounded(
        LIMITED, STRESS_SPACE, 0.5, options={"limit": 1e9}, budget=12, seeds=1,
        scenario={k: v for k, v in _hold().items() if k != "label"},
    )  # fmt: skip
    assert worst["value"] <= 0.5


def test_assert_bounded_fails_naming_the_case_on_the_planted_controller():
    with pytest.raises(AssertionError) as err:
        assert_bounded(
            LIMITED, STRESS_SPACE, 0.5, budget=30, seeds=1,
            scenario={k: v for k, v in _hold().items() if k != "label"},
        )  # fmt: skip
    text = str(err.value)
    assert "drag_scale=" in text and "current.x=" in text and "seed 0" in text
    assert "bound 0.5" in text and "[reference]" in text  # the reproducing scenario file


def _hold() -> dict:
    return HOLD


def test_space_corners_reach_every_end():
    from workbench.study.search.space import Param, Space, corners

    space = Space((Param("a", 0.0, 1.0), Param("k", choices=("x", "y", "z"))))
    pts = corners(space)
    assert {p["a"] for p in pts} == {0.0, 1.0}
    assert {p["k"] for p in pts} == {"x", "y", "z"}


def test_grid_values_follow_the_scale():
    from workbench.study.search.space import Param

    assert Param("a", 1.0, 100.0, log=True).grid(3) == pytest.approx([1.0, 10.0, 100.0])
    assert Param("n", 1, 4, integer=True).grid(7) == [1, 2, 3, 4]
    assert Param("s", 0.0, 1.0, step=0.25).grid(3) == pytest.approx([0, 0.25, 0.5, 0.75, 1.0])


def test_objective_scores_a_failed_run_as_the_penalty():
    from workbench.study.search.objective import Objective

    o = Objective("rms_steady", "norm", "quantile", 0.5)
    rows = [
        {"status": "ok", "rms_steady_x": 3.0, "rms_steady_y": 4.0, "rms_steady_z": 0.0},
        {"status": "diverged"},
        {"status": "ok", "rms_steady_x": 1.0, "rms_steady_y": 0.0, "rms_steady_z": 0.0},
    ]
    values = [o.seed_value(r, 100.0) for r in rows]
    assert values == [5.0, 100.0, 1.0]
    assert o.aggregate(values) == float(np.median(values))


@pytest.mark.parametrize("sampler", ["cmaes", "random", "grid"])
def test_every_sampler_runs_and_repeats_its_trials(tmp_path, sampler):
    def points(name: str) -> list:
        run = run_search(tune_study(6, sampler=sampler, per_round=3), out=tmp_path / name)
        (s,) = run.study.meta["studies"]
        assert [h["state"] for h in s["history"]] == ["complete"] * 6
        return [h["point"] for h in s["history"]]

    first = points("a")
    assert first == points("b")
    if sampler == "grid":  # a 5 x 5 grid on [0, 1]^2, no point twice
        assert len({(p["a"], p["b"]) for p in first}) == 6
        assert {p["a"] for p in first} <= {0.0, 0.25, 0.5, 0.75, 1.0}


def test_resume_continues_a_longer_budget_and_refuses_another_objective(tmp_path):
    from workbench.errors import UserError

    out = tmp_path / "report"
    short = run_search(tune_study(4), out=out)
    longer = run_search(tune_study(6), out=out, resume=True)
    history = longer.study.meta["studies"][0]["history"]
    assert [h["point"] for h in history[:4]] == [
        h["point"] for h in short.study.meta["studies"][0]["history"]
    ]
    assert len(history) == 6 and longer.study.meta["reused"] > 0
    other = tune_study(6, objective={"metric": "rms_whole", "axes": "x"})
    with pytest.raises(UserError, match="--resume: the stored search 'tune:shifted' ran with"):
        run_search(other, out=out, resume=True)


def test_the_tune_report_opens_with_its_verdict_and_forest_plot(tuned):
    """Tuned / default on the held-out seeds, paired by seed: the ratio of the held-out table,
    the paired t-test on the log ratios (scipy), Holm over the controllers; first on the page."""
    from scipy import stats

    from workbench.report.search_verdict import tune_table

    _, out = tuned
    assert main(["report", "--out", str(out)]) == 0  # run_search writes the data, not the page
    res = Results.load(out)
    (study,) = [s for s in res.manifest["studies"] if s["section"] == "search"]
    (row,) = [r for _, r in tune_table(res, study).iterrows()]  # one tuned controller
    held = heldout_table(res, study).iloc[0]
    assert (row["estimate"], row["lo"], row["hi"]) == (
        held["ratio"], held["ratio_lo"], held["ratio_hi"]
    )  # fmt: skip
    runs = pd.read_csv(out / "data" / "runs.csv")
    tuned_x = runs[runs["phase"] == "heldout-tuned"].set_index("seed")["rms_steady_x"]
    default_x = runs[runs["phase"] == "heldout-default"].set_index("seed")["rms_steady_x"]
    expected = stats.ttest_rel(np.log(tuned_x), np.log(default_x.loc[tuned_x.index])).pvalue
    assert row["p"] == pytest.approx(expected, rel=1e-9) and row["p_holm"] == row["p"]
    assert row["wins"] == row["pairs"] == 3 and row["verdict"] == "clearly lower"
    html = (out / "index.html").read_text()
    verdict, forest = html.index('id="verdict"'), html.index('id="forest-plot"')
    assert verdict < forest < html.index("Objective vs trial")
    assert "(clearly lower, lower on 3 of 3 seeds)" in html[verdict:forest]
    assert (out / "figures" / "forest.svg").is_file()


def test_the_stress_report_opens_with_its_worst_case(stressed):
    run, out = stressed
    assert main(["report", "--out", str(out)]) == 0
    html = (out / "index.html").read_text()
    verdict = html.index('id="verdict"')
    assert verdict < html.index("Objective vs trial") and 'id="forest-plot"' not in html
    answer = html[verdict : html.index("</div>", verdict)]
    assert "the bound 0.5 is FALSIFIED" in answer
    assert f"seed {run.study.meta['worst']['seed']}" in answer
