"""The fit of the paper's readings to its tables ([search] use = "fit"): the example in quick
mode, a planted table recovered exactly, the distance against an independent computation from
runs.csv, realizability, the paper report's section, and bad input as one line."""

from __future__ import annotations

import math
import shutil
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from workbench.cli.main import main
from workbench.report.blocks import Writer
from workbench.report.fit_outcome import experiment_runs, fit_meta, grid_scores
from workbench.report.fit_paper import FIT_DIR, paper_blocks
from workbench.report.tables import Results, paper_tables
from workbench.study.fit import FitError, FitRequest, fit_space
from workbench.study.fit_file import parse_fit
from workbench.study.fit_readings import unrealizable
from workbench.study.fit_run import choose
from workbench.study.fit_score import log_distance, scores
from workbench.study.studyfile import StudyError

ROOT = Path(__file__).resolve().parents[1]
EXAMPLE = ROOT / "examples" / "studies" / "fit_table5.toml"


@pytest.fixture(scope="module")
def fitted(tmp_path_factory):
    out = tmp_path_factory.mktemp("fit")
    code = main(["study", str(EXAMPLE), "--quick", "--jobs", "1", "--out", str(out)])
    assert code == 0
    return out, Results.load(out)


def test_example_runs_quick_and_reports_three_combinations(fitted):
    out, res = fitted
    meta = fit_meta(res)
    assert meta["fit_seeds"] == [20] and meta["confirm_seeds"] == [0, 1]  # quick: 1 and 2
    assert len(meta["tables"][0]["combinations"]) == 8  # 2 x 2 x 2 in the file
    summary = pd.read_csv(out / "tables" / "fit_summary.csv")
    assert list(summary["what"]) == ["the tables' readings", "closest", "closest realizable"]
    assert (summary["values"] == 24).all()  # Table 5 prints 24 RMS values (linear z: none)
    assert (summary["seeds"] == 2).all()
    text = (out / "index.html").read_text()
    assert "Which readings of the paper come closest" in text
    trial_runs = pd.read_csv(out / "tables" / "fit_trial_runs.csv")
    runs = pd.read_csv(out / "data" / "runs.csv")
    assert set(trial_runs["run_id"]) == set(runs["run_id"])  # every run, under its trials
    assert set(trial_runs["trial"]) == {e["name"] for e in res.experiments("fit")}
    assert len(trial_runs[trial_runs["trial"] == "fit_table5_000"]) == 9  # 9 cells x 1 seed
    # the closest has the smallest distance of the grid on the fit seeds
    grid = grid_scores(res, meta["tables"][0])
    best = grid.iloc[0]
    assert best["distance"] == grid["distance"].min()
    chosen = meta["chosen"]["table5"]
    assert (chosen["best"]["trial"], chosen["best"]["window"]) == (best["trial"], best["window"])


def test_distance_equals_an_independent_computation_from_runs_csv(fitted):
    out, res = fitted
    summary = pd.read_csv(out / "tables" / "fit_summary.csv")
    runs = pd.read_csv(out / "data" / "runs.csv").set_index("run_id")
    paper = paper_tables()
    paper = paper[(paper["table"] == "table5") & paper["value"].notna()]
    for which, row in zip(("default", "best", "realizable"), summary.itertuples(), strict=True):
        exp = res.experiment(f"fit_table5_confirm_{which}")
        col = {"whole run": "rms_whole"}.get(row.window, "rms_steady")
        assert col == "rms_whole" or row.window.startswith("steady")
        logs = []
        for cell in exp["cells"]:
            mine = runs.loc[cell["run_ids"]]
            key = cell["paper"]
            sel = paper[(paper["controller"] == key["controller"])]
            sel = sel[sel["noise_case"] == key["noise_case"]]
            for _, p in sel.iterrows():
                ours = mine[f"{col}_{p['axis']}"].astype(float).mean()
                logs.append(math.log(ours / p["value"]))
        assert len(logs) == row.values
        assert row.distance == pytest.approx(math.sqrt(np.mean(np.square(logs))), rel=1e-12)
        assert row.reproduce == sum(abs(v) <= math.log(1.25) + 1e-12 for v in logs)


def test_a_planted_table_is_recovered_exactly(fitted):
    """A synthetic 'paper' made of our own cells at one combination and window: the fit finds
    that combination and window, at distance 0, with every value reproduced."""
    _, res = fitted
    meta = fit_meta(res)["tables"][0]
    runs = experiment_runs(res, meta["trials"])
    k, window = 5, "steady"  # forecast oracle, position dead_reckoned, measurement true
    trial = meta["trials"][k]
    mine = runs[runs["trial"] == trial]
    paper = paper_tables().copy()
    t5 = (paper["table"] == "table5") & paper["value"].notna()
    for i in paper.index[t5]:
        r = paper.loc[i]
        cell = mine[
            (mine["controller"] == r["controller"]) & (mine["noise_case"] == r["noise_case"])
        ]
        paper.loc[i, "value"] = cell[f"rms_{window}_{r['axis']}"].astype(float).mean()
    ranked, _ = scores(runs, paper, "table5", tuple(meta["windows"]))
    top = ranked.iloc[0]
    assert (top["trial"], top["window"], top["distance"]) == (trial, window, 0.0)
    assert top["reproduce"] == top["values"] == 24
    assert ranked.iloc[1]["distance"] > 0  # unique
    chosen = choose(meta, runs, paper)
    assert chosen["best"]["trial"] == trial and chosen["best"]["window"] == window
    assert chosen["best"]["combination"] == meta["combinations"][k]
    assert chosen["realizable"]["trial"] != trial  # measurement true is an oracle


def test_realizable_flag_follows_the_oracle_choices(fitted):
    _, res = fitted
    meta = fit_meta(res)["tables"][0]
    grid = grid_scores(res, meta)
    combos = dict(zip(meta["trials"], meta["combinations"], strict=True))
    for _, r in grid.iterrows():
        c = combos[r["trial"]]
        assert r["realizable"] == (c["forecast"] != "oracle" and c["measurement"] != "true")
    assert unrealizable({"forecast": "oracle", "measurement": "true", "position": "measured"}) == [
        "forecast oracle",
        "measurement true",
    ]
    assert unrealizable({"position": "measured", "process_noise": "per_step"}) == []


def test_log_distance():
    assert log_distance([2.0, 0.5], [1.0, 1.0]) == pytest.approx(math.log(2))
    assert log_distance([1.0, 1.0], [1.0, 1.0]) == 0.0
    assert log_distance([1.0, math.nan], [1.0, 1.0]) == math.inf
    assert log_distance([], []) == math.inf


def test_a_diverged_run_leaves_its_combination_without_a_distance():
    rows = []
    for trial, status in (("a", "ok"), ("b", "diverged")):
        for seed in range(2):
            rows.append(
                {
                    "trial": trial,
                    "controller": "linear",
                    "noise_case": 1,
                    "ensemble_N": None,
                    "status": status if seed else "ok",
                    "duration": 100.0,
                    **{f"rms_whole_{a}": 1.0 for a in "xyz"},
                }
            )
    paper = pd.DataFrame(
        [["table5", "linear", 1, None, 0.01, "rms", a, 1.0, "m"] for a in "xy"],
        columns=list(paper_tables().columns),
    )
    ranked, _ = scores(pd.DataFrame(rows), paper, "table5", ("whole",))
    assert list(ranked["trial"]) == ["a", "b"]
    assert ranked.iloc[0]["distance"] == 0.0 and ranked.iloc[1]["distance"] == math.inf


def test_the_paper_report_shows_the_fit_from_its_subdirectory(fitted, tmp_path):
    out, _ = fitted
    empty = paper_blocks(Writer(tmp_path))
    assert "Not run for this report" in empty[-1]["text"]
    shutil.copytree(out, tmp_path / FIT_DIR)
    blocks = paper_blocks(Writer(tmp_path))
    tables = [b for b in blocks if b["kind"] == "table"]
    assert [t["title"] for t in tables] == ["The paper's readings fitted to its tables"]
    assert (tmp_path / "tables" / "paper_fit_summary.csv").is_file()
    summary = pd.read_csv(tmp_path / "tables" / "paper_fit_summary.csv")
    mine = pd.read_csv(out / "tables" / "fit_summary.csv")
    pd.testing.assert_frame_equal(summary, mine)


def _fit(tmp_path: Path, search: str, top: str = 'title = "t"\n') -> None:
    path = tmp_path / "f.toml"
    path.write_text(f"{top}[search]\n{search}\n")
    import tomllib

    parse_fit(tomllib.loads(path.read_text()), path)


@pytest.mark.parametrize(
    ("search", "message"),
    [
        ('use = "fit"\ntables = [4]', "[search] tables: value = 4: allowed one of 3, 5, 7"),
        ('use = "fit"\ntables = [5]\nsampler = "tpe"', "[search] sampler = 'tpe': a fit allows"),
        ('use = "fit"\ntables = [5, 5]', "a table is listed twice"),
        ('use = "fit"\ntables = [3]\n[search.space.table3]\nform = ["pd"]', "not a reading of"),
        (
            'use = "fit"\ntables = [5]\n[search.space.table5]\nposition = ["gps"]',
            "[search.space.table5].position: value 'gps': allowed",
        ),
        ('use = "fit"\ntables = [5]\nseeds = [0]\nheldout_seeds = 2', "seed 0 is also a fit seed"),
        ('use = "fit"\ntables = [5]\ntrials = 3', "[search] trials: unknown key"),
        ('use = "fit"\ntables = [5]\n[search.space.table7]\nposition = ["measured"]', "table7"),
    ],
)
def test_bad_fit_files_are_one_line(tmp_path, search, message):
    with pytest.raises(StudyError) as err:
        _fit(tmp_path, search)
    text = str(err.value)
    assert text.startswith("f.toml: ") and message in text and "\n" not in text


def test_a_fit_file_has_no_scenarios(tmp_path):
    with pytest.raises(StudyError, match="scenario: not allowed with"):
        _fit(tmp_path, 'use = "fit"\ntables = [5]', 'title = "t"\nscenario = []\n')


def test_bad_fit_file_exits_2_without_traceback(tmp_path, capsys):
    path = tmp_path / "f.toml"
    path.write_text('title = "t"\n[search]\nuse = "fit"\ntables = [9]\n')
    assert main(["study", str(path), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert "allowed one of 3, 5, 7" in err and "Traceback" not in err
    assert not (tmp_path / "o").exists()


def test_space_keeps_the_tables_reading_first():
    space = fit_space("table5", {"position": ["measured", "dead_reckoned"]})
    assert space.choices == {"position": ("dead_reckoned", "measured")}
    assert space.combinations()[0] == {"position": "dead_reckoned"}
    assert fit_space("table5", {"position": ["measured"]}).choices == space.choices


def test_a_parameter_needs_its_reading():
    space = fit_space(
        "table5", {"position": ["dead_reckoned", "measured"], "position_sigma": [0.1]}
    )
    assert space.choices["position_sigma"] == (0.0, 0.1)
    combos = space.combinations()
    assert {"position": "dead_reckoned", "position_sigma": 0.1} not in combos  # no fix to blur
    assert len(combos) == 3 and combos[0] == {"position": "dead_reckoned", "position_sigma": 0.0}
    with pytest.raises(FitError, match=r"position_sigma: value -1: allowed numbers 0\.\.100 m"):
        fit_space("table5", {"position_sigma": [-1]})
    with pytest.raises(FitError, match="disjoint"):
        FitRequest((space,), (1, 2), (2, 3))


def test_value_effects_are_the_smallest_distance_per_value(fitted):
    from workbench.report.fit_outcome import value_effects

    _, res = fitted
    table = fit_meta(res)["tables"][0]
    grid = grid_scores(res, table)
    effects = value_effects(grid, table).set_index(["reading", "value"])
    combos = dict(zip(table["trials"], table["combinations"], strict=True))
    for value in ("tde", "oracle"):
        mine = grid[[combos[t]["forecast"] == value for t in grid["trial"]]]
        assert effects.loc[("forecast", value), "best distance"] == mine["distance"].min()
    assert effects.loc[("window", "whole"), "best distance"] == (
        grid.loc[grid["window"] == "whole", "distance"].min()
    )


def test_run_fit_from_a_dict(tmp_path):
    import workbench

    run_fit = workbench.run_fit

    data = {
        "title": "two positions",
        "search": {
            "use": "fit",
            "tables": [7],
            "seeds": [5],
            "heldout_seeds": [0, 1],
            "space": {"table7": {"position": ["measured"], "windows": ["steady"]}},
        },
    }
    run = run_fit(data, quick=True, out=tmp_path / "o")
    meta = run.study.meta
    assert [t["combinations"] for t in meta["tables"]] == [
        [{"position": "dead_reckoned"}, {"position": "measured"}]
    ]
    assert set(meta["chosen"]["table7"]) == {"default", "best", "realizable"}
    res = Results.load(tmp_path / "o")
    assert fit_meta(res)["confirm_seeds"] == [0, 1]
    with pytest.raises(StudyError, match='needs \\[search\\] use = "fit"'):
        run_fit({"title": "t", "search": {"use": "tune"}})


def test_resume_reuses_every_run_and_chooses_the_same(fitted, tmp_path):
    from workbench.study.fit_file import execute_fit, load_fit_file
    from workbench.study.settings import run_settings
    from workbench.study.studyfile import MAX_SEEDS

    out, res = fitted
    again = tmp_path / "again"
    shutil.copytree(out, again)
    todo: list[int] = []  # the runs each pass has to simulate
    settings = run_settings(
        out=again, seeds_max=MAX_SEEDS, quick=True, jobs=1, timing_reps=None, resume=True
    )
    run = execute_fit(load_fit_file(EXAMPLE), settings, progress=lambda n: todo.append(n))
    assert todo == [0, 0] and run.outcome.reused == len(run.outcome.tasks)
    assert fit_meta(Results.load(again))["chosen"] == fit_meta(res)["chosen"]


def test_seeds_flag_is_refused_before_anything_is_written(tmp_path, capsys):
    code = main(["study", str(EXAMPLE), "--seeds", "3", "--out", str(tmp_path / "o")])
    err = capsys.readouterr().err
    assert code == 2 and "--seeds: not used by a fit" in err and "Traceback" not in err
    assert not (tmp_path / "o").exists()


def test_the_fit_report_opens_with_its_answer(fitted):
    """The sentence per table (the tables' readings, the closest, the closest realizable) is
    the report's verdict block, before the method and the tables."""
    out, _ = fitted
    html = (out / "index.html").read_text()
    verdict = html.index('id="verdict"')
    answer = html[verdict : html.index("</div>", verdict)].replace("&#39;", "'")
    assert "Table 5 (2 held-out seeds): the tables' readings on the" in answer
    assert "closest realizable" in answer
    assert verdict < html.index("Each combination of the readings") < html.index("fit_summary")
