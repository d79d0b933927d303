"""The report reads summary first: the at-a-glance figure, intervals that cannot go below
zero, nominal-model flags, the benchmark as HTML tables and long tables folded."""

from __future__ import annotations

import math
import shutil
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from workbench.cli.main import main
from workbench.report.blocks import FOLD_ROWS
from workbench.report.glance import glance_points, glance_sentences
from workbench.report.html import render_report
from workbench.report.intervals import log_t_interval
from workbench.report.markdown_blocks import markdown_blocks
from workbench.report.tables import Results, t_interval

ROOT = Path(__file__).resolve().parent.parent


def test_log_interval_stays_positive_where_the_t_interval_does_not() -> None:
    two = [0.05, 0.9]  # 2 seeds, a large spread: t = 12.7
    assert t_interval(two)[1] < 0
    mean, lo, hi = log_t_interval(two)
    assert mean == pytest.approx(0.475) and 0 < lo < mean < hi
    tight = np.random.default_rng(0).normal(1.0, 0.01, 20)
    m, tlo, thi = t_interval(tight)
    _, llo, lhi = log_t_interval(tight)
    assert llo == pytest.approx(tlo, rel=1e-4) and lhi == pytest.approx(thi, rel=1e-4)
    assert math.isnan(log_t_interval([0.3])[1])


def test_bench_markdown_becomes_tables() -> None:
    text = (ROOT / "reports" / "bench.md").read_text()
    blocks = markdown_blocks(text)
    tables = [b for b in blocks if b["kind"] == "table"]
    assert len(tables) == text.count("\n|---") + text.count("\n|:--")
    for t in tables:
        assert t["rows"] and all(len(r) == len(t["columns"]) for r in t["rows"])
    assert [b["text"] for b in blocks if b["kind"] == "subheading"][0].startswith("Per-step")


@pytest.fixture(scope="module")
def small_report(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("daily") / "reports"
    only = "table5,table7,table8"
    assert main(["compare", "--quick", "--only", only, "--out", str(out), "--jobs", "1"]) == 0
    shutil.copy(ROOT / "reports" / "bench.md", out / "bench.md")
    render_report(out)
    return out


def test_glance_comes_first_and_counts_every_paper_cell(small_report: Path) -> None:
    html = (small_report / "index.html").read_text()
    first_img = html.index("<img")
    assert html.index('id="glance-figure"') < first_img + 40
    assert html.index('id="glance"') < html.index("<details>")
    points = glance_points(Results.load(small_report))
    rms = points[~points["timing"].astype(bool)]
    # each distinct paper RMS value once: Table 5's 24 and Table 7's 9 values share the nine
    # EnKF-TDE (N = 100) values, so 24 + 9 - 9 points
    table5 = pd.read_csv(small_report / "tables" / "table5.csv")
    table7 = pd.read_csv(small_report / "tables" / "table7.csv")
    n5, n7 = (int(np.isfinite(t["paper"]).sum()) for t in (table5, table7))
    assert len(rms) == n5 + n7 - 9
    assert not rms.duplicated(["controller", "case", "N", "quantity"]).any()
    assert set(points["controller"]) >= {"linear", "tdc", "enkf_tde", "mpc"}
    sentences = glance_sentences(points)
    n = int((rms["reproduces"] == True).sum())  # noqa: E712
    assert sentences[0].startswith(f"{n} of {len(rms)} distinct paper RMS")


def test_nominal_model_cells_are_flagged(small_report: Path) -> None:
    t7 = pd.read_csv(small_report / "tables" / "table7.csv")
    assert (t7["nominal_model"] == t7["controller"].str.startswith("MPC")).all()
    md = (small_report / "tables" / "table7.md").read_text()
    rows = [line for line in md.splitlines() if line.startswith("| MPC")]
    assert rows and all("uses the nominal model" in line for line in rows)
    assert not any("nominal" in line for line in md.splitlines() if "| EnKF" in line)


def test_rms_intervals_never_below_zero(small_report: Path) -> None:
    for name in ("table5", "table7"):
        t = pd.read_csv(small_report / "tables" / f"{name}.csv")
        for kind in ("whole", "steady"):
            lo = t[f"{kind}_lo"].dropna()
            assert len(lo) and (lo > 0).all()


def test_bench_is_html_tables_and_long_tables_fold(small_report: Path) -> None:
    html = (small_report / "index.html").read_text()
    assert "<pre" not in html and "<h4>Per-step controller time" in html
    assert "| controller | median us" not in html
    n_details = html.count("<details>")
    long_tables = [
        p
        for p in (small_report / "tables").glob("*.md")
        if sum(1 for line in p.read_text().splitlines() if line.startswith("| ")) - 1 > FOLD_ROWS
        and p.stem not in ("verdicts", "yardsticks", "unsettled")  # shown unfolded
    ]
    assert n_details == len(long_tables) > 0
