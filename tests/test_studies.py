"""Studies: the TOML study file, its expansion into cells, the engine, the report and the CLI."""

from __future__ import annotations

import math
from html.parser import HTMLParser
from pathlib import Path

import pandas as pd
import pytest

from workbench.cli.main import main
from workbench.report.tables import t_interval
from workbench.study.api import run_study
from workbench.study.studyfile import StudyError, load_study_file, points, to_study

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = sorted((ROOT / "examples" / "studies").glob("*.toml"))
AXES = ("x", "y", "z")


class Page(HTMLParser):
    """The text, image sources and links of a report page."""

    def __init__(self) -> None:
        super().__init__()
        self.text: list[str] = []
        self.images: list[str] = []
        self.links: list[str] = []

    def handle_starttag(self, tag, attrs):
        a = dict(attrs)
        if tag == "img":
            self.images.append(a["src"])
        if tag == "a" and a.get("href"):
            self.links.append(a["href"])

    def handle_data(self, data):
        self.text.append(data)


def parse_page(path: Path) -> Page:
    page = Page()
    page.feed(path.read_text())
    page.close()
    return page


def write(tmp_path: Path, text: str, name: str = "study.toml") -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


SMALL = """
title = "small"
seeds = 3
baseline = "TDC"
[[scenario]]
label = "case 1"
base = "paper-case1"
duration = 4.0
steady_start = 2.0
[[controller]]
label = "TDC"
name = "tdc"
[[controller]]
label = "EnKF"
name = "enkf_tde"
estimator_options = { n_ensemble = 20 }
"""


# --- the examples, run in quick mode -------------------------------------------------------------


@pytest.fixture(scope="module", params=[p.stem for p in EXAMPLES])
def example_report(request, tmp_path_factory):
    out = tmp_path_factory.mktemp(request.param)
    path = ROOT / "examples" / "studies" / f"{request.param}.toml"
    code = main(["study", str(path), "--quick", "--jobs", "2", "--out", str(out)])
    assert code == 0
    return path, out


def test_examples_exist():
    names = {p.stem for p in EXAMPLES}
    assert {"helix_current", "sampling_time", "drag_uncertainty"} <= names


def test_example_report_shows_every_label_and_figure(example_report):
    path, out = example_report
    study = load_study_file(path)
    page = parse_page(out / "index.html")
    text = " ".join(page.text)
    for c in study.controllers:
        assert c.label in text
    for s in study.scenarios:
        assert s.label in text
    assert page.images, "the study report has figures"
    for src in page.images + [h for h in page.links if not h.startswith("#")]:
        assert (out / src).is_file(), src
    runs = pd.read_csv(out / "data" / "runs.csv")
    assert (runs["status"] == "ok").all()


def test_example_table_cell_recomputed_from_runs_csv(example_report):
    path, out = example_report
    table = pd.read_csv(out / "tables" / "study_summary.csv")
    runs = pd.read_csv(out / "data" / "runs.csv")
    row = table.iloc[len(table) // 2]
    mine = runs[
        (runs["scenario_digest"] == row["scenario_digest"]) & (runs["spec_key"] == row["spec_key"])
    ]
    assert len(mine) == 2  # quick mode: 2 seeds
    values = mine["rms_steady_y"].to_numpy(float)
    mean = values.mean()
    # on the log scale (an RMS is positive): h = t(0.975, 1 dof) s / (mean sqrt(n))
    h = 12.706204736174707 * values.std(ddof=1) / (mean * math.sqrt(2))
    assert row["rms_steady_y_mean"] == pytest.approx(mean, rel=1e-12)
    assert row["rms_steady_y_lo"] == pytest.approx(mean * math.exp(-h), rel=1e-9)
    assert row["rms_steady_y_hi"] == pytest.approx(mean * math.exp(h), rel=1e-9)
    assert row["rms_steady_y_lo"] > 0
    md = (out / "tables" / "study_summary.md").read_text()
    assert f"{mean:.4g}" in md


def test_rerender_is_identical(example_report, tmp_path):
    _, out = example_report
    before = {p.name: p.read_bytes() for p in (out / "figures").glob("*.svg")}
    assert main(["report", "--out", str(out)]) == 0
    after = {p.name: p.read_bytes() for p in (out / "figures").glob("*.svg")}
    assert before == after


# --- expansion ------------------------------------------------------------------------------------


def test_two_sweeps_expand_to_the_cartesian_product(tmp_path):
    text = (
        SMALL
        + """
[[scenario]]
label = "case 2"
name = "paper-case2"
[[sweep]]
field = "T"
values = [0.01, 0.02]
[[sweep]]
field = "controller.EnKF.estimator_options.n_ensemble"
values = [10, 20, 40]
"""
    )
    study = load_study_file(write(tmp_path, text))
    assert points(study) == [
        {"T": t, "controller.EnKF.estimator_options.n_ensemble": n}
        for t in (0.01, 0.02)
        for n in (10, 20, 40)
    ]
    cells = to_study(study).experiments[0].cells
    assert len(cells) == 2 * 3 * 2 * 2  # T x n_ensemble x scenarios x controllers
    labels = {tuple(c.labels.values()) for c in cells}
    assert len(labels) == len(cells)
    assert ("case 2", 0.02, 40, "EnKF") in labels
    cell = next(c for c in cells if tuple(c.labels.values()) == ("case 2", 0.02, 40, "EnKF"))
    assert cell.scenario.T == 0.02 and cell.scenario.noise_case == 2
    assert cell.spec.options == {"estimator_options": {"n_ensemble": 40}}
    tdc = [c for c in cells if c.labels["controller"] == "TDC" and c.labels["T"] == 0.01]
    assert len({(c.scenario.digest(), c.spec.key()) for c in tdc}) == 2  # one run per scenario


def test_sub_table_sweeps_keep_the_other_fields(tmp_path):
    text = """
title = "helix radius"
seeds = [3, 5]
[[scenario]]
label = "helix"
base = "paper-case2"
[scenario.reference]
kind = "helix"
period = 40.0
[[controller]]
label = "TDC"
name = "tdc"
[[sweep]]
field = "reference.radius"
values = [1.0, 4.0]
[[sweep]]
field = "noise.r"
values = [[0.1, 0.2, 0.3]]
"""
    study = load_study_file(write(tmp_path, text))
    cells = to_study(study).experiments[0].cells
    assert [c.scenario.reference.radius for c in cells] == [1.0, 4.0]
    assert all(c.scenario.reference.period == 40.0 for c in cells)
    assert all(c.scenario.noise.r == (0.1, 0.2, 0.3) for c in cells)
    assert all(c.scenario.noise.q == cells[0].scenario.noise.q for c in cells)
    assert cells[0].seeds == (3, 5)


# --- the paired comparison ------------------------------------------------------------------------


def test_paired_comparison_matches_per_seed_rows(tmp_path):
    out = tmp_path / "out"
    path = write(tmp_path, SMALL)
    assert main(["study", str(path), "--jobs", "1", "--out", str(out)]) == 0
    paired = pd.read_csv(out / "tables" / "study_paired.csv")
    runs = pd.read_csv(out / "data" / "runs.csv")
    row = paired[paired["metric"] == "rms_whole_x"].iloc[0]
    a = runs[runs["spec_key"] == row["spec_key"]].set_index("seed")["rms_whole_x"]
    b = runs[runs["spec_key"] == row["baseline_spec_key"]].set_index("seed")["rms_whole_x"]
    assert list(a.index) == list(b.index) == [0, 1, 2]
    # an RMS is positive: the geometric mean of the per-seed ratios, a t-interval on the logs
    logs = [math.log(a[s] / b[s]) for s in range(3)]
    m, lo, hi = t_interval(logs)
    assert row["ratio_mean"] == pytest.approx(math.exp(m), rel=1e-12)
    assert (row["ratio_lo"], row["ratio_hi"]) == pytest.approx((math.exp(lo), math.exp(hi)))
    assert math.isnan(row["diff_mean"])  # one statistic per quantity: no linear difference
    assert row["n_better"] == sum(v < 0 for v in logs)
    assert row["pairs"] == 3
    assert row["controller"] == "EnKF" and row["baseline"] == "TDC"


# --- bad files: exit 2, one line naming the key, nothing written ----------------------------------

BAD = {
    "unknown key": ('colour = "red"\n' + SMALL, "colour: unknown key"),
    "unknown controller key": (SMALL + 'colour = "red"\n', "[[controller]] 2 colour: unknown key"),
    "unknown sweep field": (
        SMALL + '[[sweep]]\nfield = "wobble"\nvalues = [1]\n',
        "[[sweep]] 1 field = 'wobble': unknown sweep field",
    ),
    "sweep value out of range": (
        SMALL + '[[sweep]]\nfield = "T"\nvalues = [0.01, -0.5]\n',
        "[[sweep]] 1 field = 'T' value -0.5",
    ),
    "sweep option out of range": (
        SMALL
        + '[[sweep]]\nfield = "controller.EnKF.estimator_options.n_ensemble"\nvalues = [20, 1]\n',
        "[[sweep]] 1 field = 'controller.EnKF.estimator_options.n_ensemble' value 1",
    ),
    "unknown controller": (
        SMALL.replace('name = "enkf_tde"', 'name = "enkf_tdee"'),
        "[[controller]] 2 name = 'enkf_tdee': unknown controller",
    ),
    "unknown option": (
        SMALL.replace("estimator_options = {", "options = { gain = 2 }\nestimator_options = {"),
        "[[controller]] 2 ('EnKF') options",
    ),
    "option of the wrong type": (
        SMALL.replace("n_ensemble = 20 }", 'n_ensemble = "20" }'),
        "[[controller]] 2 ('EnKF') options",
    ),
    "empty scenario list": (
        'title = "t"\nscenario = []\n[[controller]]\nlabel = "a"\nname = "tdc"\n',
        "[[scenario]]: at least one entry",
    ),
    "no controller": (
        'title = "t"\n[[scenario]]\nlabel = "a"\nname = "paper-case1"\n',
        "[[controller]]: at least one entry",
    ),
    "baseline not a label": (SMALL.replace('baseline = "TDC"', 'baseline = "tdc"'), "baseline"),
    "duplicated label": (SMALL.replace('label = "EnKF"', 'label = "TDC"'), "duplicated label"),
    "bad scenario field": (SMALL.replace("duration = 4.0", "duration = -4.0"), "duration"),
}


@pytest.mark.parametrize("case", sorted(BAD))
def test_bad_study_file(case, tmp_path, capsys):
    text, needle = BAD[case]
    path = write(tmp_path, text)
    out = tmp_path / "out"
    assert main(["study", str(path), "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1, err
    assert err.startswith("error: study.toml: "), err
    assert needle in err, err
    assert "Traceback" not in err
    assert not out.exists()
    with pytest.raises(StudyError):
        load_study_file(path)


# --- workers do not change numbers ----------------------------------------------------------------

ACCURACY = [f"rms_{k}_{a}" for k in ("whole", "steady") for a in AXES] + ["effort", "status"]


def test_one_and_two_workers_give_identical_numbers(tmp_path):
    text = (
        SMALL.replace("seeds = 3", "seeds = 2")
        + """
[[controller]]
label = "KF-TDE"
name = "kf_tde"
[[sweep]]
field = "drag_scale"
values = [0.5, 2.0]
"""
    )
    path = write(tmp_path, text)
    one = run_study(path, jobs=1)
    two = run_study(path, jobs=2, out=tmp_path / "two")
    assert len(one) == 2 * 3 * 2  # drag x controllers x seeds
    assert set(one["controller"]) == {"TDC", "KF-TDE", "EnKF"}
    assert list(one["drag_scale"].unique()) == [0.5, 2.0]
    pd.testing.assert_frame_equal(one[ACCURACY], two[ACCURACY])
    assert (tmp_path / "two" / "data" / "runs.csv").is_file()


def test_resume_reuses_every_run_and_bench_times_a_study(tmp_path, capsys):
    from workbench.cli.bench import bench_study

    path = write(tmp_path, SMALL.replace("seeds = 3", "seeds = 2"))
    out = tmp_path / "out"
    assert main(["study", str(path), "--jobs", "1", "--out", str(out)]) == 0
    first = pd.read_csv(out / "data" / "runs.csv")
    capsys.readouterr()
    assert main(["study", str(path), "--jobs", "1", "--out", str(out), "--resume"]) == 0
    assert "(4 reused," in capsys.readouterr().out
    pd.testing.assert_frame_equal(first, pd.read_csv(out / "data" / "runs.csv"))
    timed = bench_study(str(path), quick=True)
    assert timed["runs"] == 4 and timed["cells"] == 2 and timed["wall_s"] > 0


def test_sweeps_of_one_sub_table_combine(tmp_path):
    text = (
        SMALL
        + """
[[sweep]]
field = "noise.q"
values = [[0.0, 0.0, 0.0]]
[[sweep]]
field = "noise.r"
values = [[0.1, 0.2, 0.3], [1.0, 1.0, 1.0]]
"""
    )
    cells = to_study(load_study_file(write(tmp_path, text))).experiments[0].cells
    assert {c.scenario.noise.q for c in cells} == {(0.0, 0.0, 0.0)}
    assert [c.scenario.noise.r for c in cells[::2]] == [(0.1, 0.2, 0.3), (1.0, 1.0, 1.0)]


def test_a_combination_of_valid_sweep_values_can_still_be_invalid(tmp_path, capsys):
    text = (
        SMALL
        + """
[[sweep]]
field = "T"
values = [0.01, 0.02]
[[sweep]]
field = "duration"
values = [4.0, 4.01]
"""
    )
    out = tmp_path / "out"
    assert main(["study", str(write(tmp_path, text)), "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert "sweep point" in err and "duration=4.01" in err and len(err.splitlines()) == 1
    assert not out.exists()


def test_failed_runs_are_counted_not_averaged(tmp_path):
    faulty = ROOT / "tests" / "helpers" / "faulty_controllers.py"
    text = (
        SMALL.replace("seeds = 3", "seeds = 2")
        + f"""
[[controller]]
label = "raises"
name = "{faulty}:RaiseAtStep"
"""
    )
    out = tmp_path / "out"
    # every run of "raises" failed: exit 1, and the report still says why
    assert main(["study", str(write(tmp_path, text)), "--jobs", "1", "--out", str(out)]) == 1
    table = pd.read_csv(out / "tables" / "study_summary.csv")
    row = table[table["controller"] == "raises"].iloc[0]
    assert row["ok"] == 0 and row["status"].startswith("0/2 ok; 2 failed")
    assert math.isnan(row["rms_whole_x_mean"])
    paired = pd.read_csv(out / "tables" / "study_paired.csv")
    assert (paired[paired["controller"] == "raises"]["pairs"] == 0).all()
    assert "2 runs did not finish ok" in (out / "index.html").read_text()


def test_schema_matches_the_parser_and_the_examples():
    import json
    import tomllib

    from workbench.study.studyfile import TOP_KEYS
    from workbench.study.studyschema import study_schema

    schema = json.loads(json.dumps(study_schema()))  # plain JSON
    props = schema["properties"]
    assert set(props) == set(TOP_KEYS)
    entry = {k: props[k]["items"]["properties"] for k in ("scenario", "controller", "sweep")}
    assert {"T", "drag_scale", "current", "reference", "noise", "base", "name"} <= set(
        entry["scenario"]
    )
    for path in EXAMPLES:
        data = tomllib.loads(path.read_text())
        assert set(schema["required"]) <= set(data) <= set(props), path.name
        for key, fields in entry.items():
            for item in data.get(key, []):
                assert set(item) <= set(fields), (path.name, key, item)
        builtin = set(props["metrics"]["items"]["anyOf"][0]["enum"])
        assert {m for m in data.get("metrics", []) if ".py:" not in m} <= builtin
