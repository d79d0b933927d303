"""Studies: the example study files in quick mode (every label, figure and recomputed cell,
rerendering) and the study schema against the parser and the examples."""

from __future__ import annotations

import math
import tomllib
from html.parser import HTMLParser
from pathlib import Path

import pandas as pd
import pytest

from workbench.cli.main import main
from workbench.study.studyfile import load_study_file

ROOT = Path(__file__).resolve().parents[1]
# the grid studies (a file with a [search] table asks by search: tests/test_search_examples.py)
EXAMPLES = sorted(
    p
    for p in (ROOT / "examples" / "studies").glob("*.toml")
    if "search" not in tomllib.loads(p.read_text())
)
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


# --- the examples, run in quick mode -------------------------------------------------------------


# one xdist group per example: each report is built once, and the examples share both workers
@pytest.fixture(
    scope="module",
    params=[
        pytest.param(p.stem, marks=pytest.mark.xdist_group(f"example-{p.stem}")) for p in EXAMPLES
    ],
)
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
    md = (out / "tables" / "study_summary_axes.md").read_text()  # the per-axis columns, folded
    assert f"{mean:.4g}" in md
    # the combined 3-D column heads the open table: sqrt of the summed squared axis RMS per run
    per_run = [math.sqrt(sum(r[f"rms_steady_{a}"] ** 2 for a in AXES)) for _, r in mine.iterrows()]
    assert row["rms_steady_3d_mean"] == pytest.approx(sum(per_run) / len(per_run), rel=1e-12)
    head = (out / "tables" / "study_summary.md").read_text().splitlines()[2]
    assert "rms_steady_3d (m), mean [95% CI]" in head and "rms_steady_y" not in head


def test_rerender_is_identical(example_report, tmp_path):
    _, out = example_report
    before = {p.name: p.read_bytes() for p in (out / "figures").glob("*.svg")}
    assert main(["report", "--out", str(out)]) == 0
    after = {p.name: p.read_bytes() for p in (out / "figures").glob("*.svg")}
    assert before == after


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
