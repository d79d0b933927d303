"""`compare` writes every table and figure as one reproducible HTML report."""

from __future__ import annotations

import math
from html.parser import HTMLParser
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from scipy import stats

from workbench.cli.main import main
from workbench.report.tables import paper_tables, t_interval
from workbench.study.results import ResultStore

TIMING = ("step_us", "run_compute_s", "wall_s", "solver_time")

PAPER_TABLES = ["table3", "table4", "table5", "fig5", "table7", "table8"]
OTHER_TABLES = ["claim_tdc", "claim_mpc", "verdicts", "assumptions", "controllers", "scenarios"]
READINGS = ["reading_forecast", "reading_linear", "reading_tdc", "reading_process_noise"]
FIGURES = [
    "fig4_case1",
    "fig4_case2",
    "fig4_case3",
    "fig5_sampling",
    "fig6_ensemble",
    "fig7_errors",
    "fig7_3d",
    "fig8_mpc",
    "table3_rms",
    "table4_time",
    "table5_rms",
    "table7_rms",
    "table8_distribution",
]


def deterministic(frame: pd.DataFrame) -> pd.DataFrame:
    """A runs table without the wall-clock columns (those differ run to run by nature)."""
    keep = [c for c in frame.columns if not any(t in c for t in TIMING)]
    return frame[sorted(keep)].reset_index(drop=True)


class Page(HTMLParser):
    """Collects what the tests check: tables (rows), images, links; and tag balance."""

    VOID = {"meta", "img", "br", "hr", "link", "input"}

    def __init__(self) -> None:
        super().__init__()
        self.stack: list[str] = []
        self.errors: list[str] = []
        self.tables: list[int] = []
        self.images: list[str] = []
        self.links: list[str] = []
        self.text: list[str] = []

    def handle_starttag(self, tag, attrs):
        a = dict(attrs)
        if tag == "table":
            self.tables.append(0)
        if tag == "tr" and "tbody" in self.stack:
            self.tables[-1] += 1
        if tag == "img":
            self.images.append(a["src"])
        if tag == "a" and a.get("href"):
            self.links.append(a["href"])
        if tag not in self.VOID:
            self.stack.append(tag)

    def handle_endtag(self, tag):
        if not self.stack or self.stack[-1] != tag:
            self.errors.append(f"unbalanced </{tag}> with open {self.stack[-3:]}")
            return
        self.stack.pop()

    def handle_data(self, data):
        self.text.append(data)


# `quick` (tests/conftest.py): one full `compare --quick` for the whole test run, read-only


def test_quick_writes_every_table_and_figure(quick: Path) -> None:
    for name in PAPER_TABLES + OTHER_TABLES + READINGS:
        csv = quick / "tables" / f"{name}.csv"
        assert csv.is_file(), name
        assert (quick / "tables" / f"{name}.md").is_file(), name
        assert len(pd.read_csv(csv)) > 0, f"{name} has no rows"
    for name in FIGURES:
        svg = quick / "figures" / f"{name}.svg"
        assert svg.is_file(), name
        assert svg.read_text().lstrip().startswith("<?xml"), name
    runs = pd.read_csv(quick / "data" / "runs.csv")
    assert len(runs) == runs["run_id"].nunique() > 100
    manifest = ResultStore(quick).read_manifest()
    assert manifest["settings"]["seeds"] == 2 and manifest["settings"]["quick"] is True
    assert manifest["provenance"]["cpu"] and "numpy" in manifest["provenance"]["packages"]


def test_html_parses_and_references_exist(quick: Path) -> None:
    html = (quick / "index.html").read_text()
    page = Page()
    page.feed(html)
    page.close()
    assert page.errors == []
    assert page.stack == []
    assert len(page.tables) >= 18 and all(n > 0 for n in page.tables), page.tables
    assert len(page.images) >= len(FIGURES)
    for ref in page.images + [h for h in page.links if not h.startswith("#")]:
        assert (quick / ref).is_file(), ref
    for anchor in (h[1:] for h in page.links if h.startswith("#")):
        assert f'id="{anchor}"' in html, anchor
    text = " ".join(page.text)
    for needed in ("Reproducing the paper", "Model and assumptions", "git commit", "wall time"):
        assert needed in text


def test_user_strings_are_escaped(quick: Path) -> None:
    html = (quick / "index.html").read_text()
    assert "<script>" not in html
    assert "step raised RuntimeError: &lt;script&gt;alert(1)&lt;/script&gt;" in html
    failures = pd.read_csv(quick / "tables" / "failures.csv")
    evil = "step raised RuntimeError: <script>alert(1)</script> (faulty_controllers.py, line "
    assert failures["reason"].str.startswith(evil).any()


def test_controller_names_are_escaped(serial: Path) -> None:
    """The registry refuses such names; a label that gets through anyway is still escaped."""
    evil = "<script>alert(1)</script>"
    manifest = ResultStore(serial).read_manifest()
    for exp in manifest["experiments"]:
        for cell in exp["cells"]:
            cell["label"] = evil
            for key in cell["labels"]:
                if key in ("reading", "controller"):
                    cell["labels"][key] = evil
    for ctrl in manifest["controllers"]:
        ctrl["label"] = ctrl["name"] = evil
        ctrl["options_in_force"] = {"note": evil}
    ResultStore(serial).write_manifest(manifest)
    try:
        assert main(["report", "--out", str(serial)]) == 0
        html = (serial / "index.html").read_text()
        assert "<script>" not in html
        assert html.count("&lt;script&gt;alert(1)&lt;/script&gt;") >= 5
    finally:  # leave the fixture as it was for the other tests
        assert main(["compare", *SMALL, "--out", str(serial), "--jobs", "1", "--resume"]) == 0


def test_one_cell_recomputed_from_raw_runs(quick: Path) -> None:
    """TDC, case 2, axis y of Table 5, from runs.csv with scipy's own t-interval, taken on the
    log of the mean (delta-method scale s / (mean sqrt(n))): an RMS interval stays above 0."""
    runs = pd.read_csv(quick / "data" / "runs.csv")
    manifest = ResultStore(quick).read_manifest()
    exp = next(e for e in manifest["experiments"] if e["name"] == "table5")
    cell = next(c for c in exp["cells"] if c["labels"] == {"controller": "TDC", "case": 2})
    mine = runs[
        (runs["scenario_digest"] == cell["scenario_digest"])
        & (runs["spec_key"] == cell["spec_key"])
    ]
    assert sorted(mine["seed"]) == [0, 1] and set(mine["status"]) == {"ok"}
    for kind in ("whole", "steady"):
        x = mine[f"rms_{kind}_y"].to_numpy()
        log_scale = stats.sem(x) / x.mean()
        lo, hi = np.exp(stats.t.interval(0.95, len(x) - 1, loc=np.log(x.mean()), scale=log_scale))
        assert 0 < lo < x.mean() < hi
        table = pd.read_csv(quick / "tables" / "table5.csv")
        row = table[(table["controller"] == "TDC") & (table["case"] == 2) & (table["axis"] == "y")]
        assert row[f"{kind}_mean"].item() == pytest.approx(x.mean(), rel=1e-12)
        assert row[f"{kind}_lo"].item() == pytest.approx(lo, rel=1e-9)
        assert row[f"{kind}_hi"].item() == pytest.approx(hi, rel=1e-9)
        paper = row["paper"].item()
        assert paper == pytest.approx(1.2472)  # the package copy of the paper's Table 5
        assert row[f"ratio_{kind}"].item() == pytest.approx(x.mean() / paper)


def test_shared_runs_give_the_same_numbers_in_every_table(quick: Path) -> None:
    t3 = pd.read_csv(quick / "tables" / "table3.csv")
    t5 = pd.read_csv(quick / "tables" / "table5.csv")
    a = t3[t3["N"] == 100].sort_values(["case", "axis"])
    b = t5[t5["controller"] == "EnKF-TDE (N=100)"].sort_values(["case", "axis"])
    np.testing.assert_array_equal(a["whole_mean"].to_numpy(), b["whole_mean"].to_numpy())
    np.testing.assert_array_equal(a["steady_mean"].to_numpy(), b["steady_mean"].to_numpy())


def test_headline_claims_recomputed_against_the_papers_own_table(quick: Path) -> None:
    claim = pd.read_csv(quick / "tables" / "claim_tdc.csv")
    assert len(claim) == 9
    worst = claim.loc[claim["paper_table"].idxmin()]
    assert (worst["case"], worst["axis"]) == (3, "x")
    assert worst["paper_table"] == pytest.approx((1 - 0.0238 / 0.0329) * 100)
    mpc = pd.read_csv(quick / "tables" / "claim_mpc.csv")
    assert mpc["paper_table"].min() == pytest.approx((1 - 0.093 / 0.889) * 100)
    assert set(mpc["mpc"]) >= {"MPC (casadi)", "MPC (osqp)"}
    assert mpc["mpc"].value_counts().max() == 3  # one row per case, no duplicate backend


def test_diverged_cells_show_status_not_numbers(quick: Path) -> None:
    table = pd.read_csv(quick / "tables" / "reading_tdc.csv")
    literal = table[table["reading"] == "eq. (15) literal"]
    assert (literal["no_value"] == "diverged").all()
    assert literal["whole_mean"].isna().all()
    assert literal["status"].str.contains(r"diverged \(t = ").all()
    md = (quick / "tables" / "reading_tdc.md").read_text()
    assert "| diverged |" in md


def test_t_interval_matches_scipy() -> None:
    x = np.random.default_rng(3).normal(2.0, 0.5, 7)
    mean, lo, hi = t_interval(x)
    ref = stats.t.interval(0.95, 6, loc=x.mean(), scale=stats.sem(x))
    assert (mean, lo, hi) == pytest.approx((x.mean(), *ref), rel=1e-12)
    assert math.isnan(t_interval([1.0])[1])


def test_paper_tables_ship_with_the_package() -> None:
    paper = paper_tables()
    assert len(paper) == 87
    sel = (paper["table"] == "table5") & (paper["controller"] == "tdc") & (paper["axis"] == "x")
    assert paper.loc[sel & (paper["noise_case"] == 3), "value"].item() == 0.0329


SMALL = ["--quick", "--seeds", "2", "--only", "fig4,reading_tdc"]


@pytest.fixture(scope="module")
def serial(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("serial") / "r"
    assert main(["compare", *SMALL, "--out", str(out), "--jobs", "1"]) == 0
    return out


def test_results_identical_with_1_and_2_workers(serial: Path, tmp_path: Path) -> None:
    out = tmp_path / "r"
    assert main(["compare", *SMALL, "--out", str(out), "--jobs", "2"]) == 0
    a = deterministic(pd.read_csv(serial / "data" / "runs.csv"))
    b = deterministic(pd.read_csv(out / "data" / "runs.csv"))
    pd.testing.assert_frame_equal(a, b)
    assert (a["status"] == "diverged").sum() == 6  # the literal eq. (15) runs, kept as rows


def test_rerendered_report_is_byte_identical(serial: Path) -> None:
    before = {p.name: p.read_bytes() for p in (serial / "figures").glob("*.svg")}
    tables = {p.name: p.read_bytes() for p in (serial / "tables").glob("*.csv")}
    assert before
    (serial / "figures" / "stale.svg").write_text("<svg/>")  # from an older report
    assert main(["report", "--out", str(serial)]) == 0
    assert not (serial / "figures" / "stale.svg").exists()
    assert {p.name: p.read_bytes() for p in (serial / "figures").glob("*.svg")} == before
    assert {p.name: p.read_bytes() for p in (serial / "tables").glob("*.csv")} == tables


@pytest.mark.serial  # a Dask cluster of its own, with its connection timeouts
def test_dask_executor_gives_identical_results(serial: Path, tmp_path: Path) -> None:
    from distributed import LocalCluster

    out = tmp_path / "r"
    # its HTTP server on any free port: two suites at once must not both ask for 8787
    with LocalCluster(
        processes=False, n_workers=1, threads_per_worker=2, dashboard_address=":0"
    ) as cluster:
        rc = main(
            ["compare", *SMALL, "--out", str(out), "--executor", "dask"]
            + ["--scheduler", cluster.scheduler_address]
        )
    assert rc == 0
    a = deterministic(pd.read_csv(serial / "data" / "runs.csv"))
    b = deterministic(pd.read_csv(out / "data" / "runs.csv"))
    pd.testing.assert_frame_equal(a, b)


def test_config_options_apply_and_the_experiments_own_option_wins(tmp_path: Path) -> None:
    cfg = tmp_path / "compare.toml"
    cfg.write_text(
        "seeds = 1\nquick = true\n[controllers.enkf_tde]\n"
        'implementation = "reference"\nestimator_options = { n_ensemble = 50 }\n'
    )
    out = tmp_path / "r"
    assert main(["compare", "--config", str(cfg), "--only", "fig4", "--out", str(out)]) == 0
    manifest = ResultStore(out).read_manifest()
    assert manifest["settings"]["seeds"] == 1
    (ctrl,) = manifest["controllers"]
    assert ctrl["options_in_force"]["implementation"] == "reference"  # from the config
    # Figure 4 is N = 100 whatever (the config's estimator_options.n_ensemble yields to it)
    assert ctrl["options_in_force"]["estimator_options"]["n_ensemble"] == 100
    html = (out / "index.html").read_text()
    assert "implementation=reference" in html
