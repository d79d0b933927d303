"""The study report's tables in one grouped pass give the numbers the per-cell loops give, bit
for bit: the t-interval of every cell at once, the run counts and status lines, the summary
(`mean_interval`) and the paired comparison (`paired`), on a study with diverged runs, an
unsorted seed list, several controllers and a sweep."""

from __future__ import annotations

import math
import struct
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from hypothesis import given
from hypothesis import strategies as st

from workbench.report import study_tables
from workbench.report.grouped import cell_statuses, grouped_t_interval
from workbench.report.intervals import mean_interval, mean_intervals, paired
from workbench.report.tables import Results, cell_status, t_interval
from workbench.study import metric_registry
from workbench.study.api import execute_study
from workbench.study.settings import run_settings
from workbench.study.studyfile import MAX_SEEDS

STUDY = """
title = "grouped tables"
seeds = [5, 3, 9, 1]
baseline = "TDC"
metrics = ["rms_whole", "rms_steady", "effort"]

[[scenario]]
label = "short"
base = "paper-case2"
duration = 1.0
steady_start = 0.5

[[scenario]]
label = "tight"
base = "paper-case3"
duration = 1.0
steady_start = 0.5
divergence_bound = 5.0

[[controller]]
label = "Linear (PD)"
name = "linear"

[[controller]]
label = "TDC"
name = "tdc"

[[controller]]
label = "KF-TDE"
name = "kf_tde"

[[sweep]]
field = "drag_scale"
values = [0.5, 2.0]
"""


def bits(value):
    if isinstance(value, float):
        return ("nan",) if math.isnan(value) else struct.pack("<d", value)
    return value


@pytest.fixture(scope="module")
def study(tmp_path_factory) -> tuple[Results, dict]:
    root = tmp_path_factory.mktemp("grouped")
    (root / "s.toml").write_text(STUDY)
    settings = run_settings(out=root / "out", seeds_max=MAX_SEEDS, jobs=1, timing_reps=None)
    execute_study(root / "s.toml", settings)
    res = Results.load(root / "out")
    return res, res.manifest["studies"][0]


values = st.lists(
    st.one_of(
        st.floats(min_value=-1e100, max_value=1e100),
        st.floats(min_value=-1e3, max_value=1e3),
        st.sampled_from([math.nan, math.inf, -math.inf]),
    ),
    max_size=12,
)


@given(st.lists(values, min_size=1, max_size=6))
def test_grouped_intervals_are_each_cells_interval(groups: list[list[float]]) -> None:
    owner = np.repeat(np.arange(len(groups)), [len(g) for g in groups])
    flat = [v for g in groups for v in g]
    mean, lo, hi = grouped_t_interval(owner, flat, len(groups))
    for i, g in enumerate(groups):
        assert tuple(map(bits, (mean[i], lo[i], hi[i]))) == tuple(map(bits, t_interval(g)))


positive_values = st.lists(
    st.one_of(
        st.floats(min_value=1e-6, max_value=1e6),
        st.sampled_from([math.nan, math.inf, -math.inf, 0.0]),
    ),
    max_size=12,
)


@given(st.lists(positive_values, min_size=1, max_size=6), st.lists(values, min_size=1, max_size=6))
def test_mean_intervals_are_each_cells_mean_interval(
    positive: list[list[float]], signed: list[list[float]]
) -> None:
    """The summary's intervals of every cell at once (grouped by size) are `mean_interval` of
    each cell, bit for bit: log scale for a positive metric, linear for a signed one."""
    for groups, is_positive in ((positive, True), (signed, False)):
        got = mean_intervals(groups, is_positive)
        for g, interval in zip(groups, got, strict=True):
            want = mean_interval(g, is_positive)
            assert tuple(map(bits, interval)) == tuple(map(bits, want)), g


def test_status_of_every_cell_at_once(study) -> None:
    res, s = study
    cells = [c for c, _ in study_tables.study_cells(res, s)]
    assert [cell_status(c, res.cell_runs(c)) for c in cells] == cell_statuses(
        cells, res.runs_of_cells(cells)
    )
    assert any("diverged" in cell_status(c, res.cell_runs(c))["summary"] for c in cells)


def test_summary_and_paired_tables_are_the_per_cell_numbers(study) -> None:
    res, s = study
    _equal(study_tables.summary_table(res, s), summary_per_cell(res, s))
    paired = study_tables.paired_table(res, s)
    # sweep x scenarios x other controllers x columns (rms x, y, z and 3-D twice, effort)
    assert len(paired) == 2 * 2 * 2 * 9
    _equal(paired, paired_per_cell(res, s))


def _equal(a: pd.DataFrame, b: pd.DataFrame) -> None:
    assert list(a.columns) == list(b.columns) and len(a) == len(b)
    for col in a.columns:
        assert [bits(v) for v in a[col]] == [bits(v) for v in b[col]], col


# --- the per-cell loops these replace, as they were --------------------------------------------


def summary_per_cell(res: Results, study: dict) -> pd.DataFrame:
    data = study_tables.study_data(res, study)
    rows = []
    for cell, _ in study_tables.study_cells(res, study):
        runs = with_derived(res.cell_runs(cell), data.metrics)
        ok = study_tables._ok(runs)
        row = {k: study_tables._plain(cell["labels"][k]) for k in study_tables.label_names(study)}
        row.update(
            scenario_digest=cell["scenario_digest"],
            spec_key=cell["spec_key"],
            runs=len(cell["seeds"]),
            ok=len(ok),
            status=cell_status(cell, runs)["summary"],
        )
        for m, c in data.columns():
            vals = ok[c].astype(float) if len(ok) and c in ok else []
            row[f"{c}_mean"], row[f"{c}_lo"], row[f"{c}_hi"] = mean_interval(vals, m.positive)
            row[f"{c}_reason"] = ""
        rows.append(row)
    return pd.DataFrame(rows)


def with_derived(runs: pd.DataFrame, metrics: list) -> pd.DataFrame:
    """A cell's runs with the derived metrics' columns (the combined 3-D RMS), as computed
    from the rows."""
    runs = runs.copy()
    for m in metrics:
        if m.source == "derived":
            runs[m.columns()[0]] = metric_registry.derived_values(m, runs) if len(runs) else []
    return runs


def paired_values(a: pd.DataFrame, b: pd.DataFrame, col: str):
    if not len(a) or not len(b) or col not in a or col not in b:
        return np.array([]), np.array([])
    left = study_tables._ok(a).set_index("seed")[col].astype(float)
    right = study_tables._ok(b).set_index("seed")[col].astype(float)
    both = left.to_frame("a").join(right.to_frame("b"), how="inner")
    return both["a"].to_numpy(), both["b"].to_numpy()


def paired_per_cell(res: Results, study: dict) -> pd.DataFrame:
    meta = study["meta"]
    data = study_tables.study_data(res, study)
    cells = study_tables.study_cells(res, study)
    base = {(g["point"], g["scenario"]): c for c, g in cells if study_tables._is_base(g, meta)}
    rows = []
    for cell, g in cells:
        if study_tables._is_base(g, meta) or (g["point"], g["scenario"]) not in base:
            continue
        partner = base[(g["point"], g["scenario"])]
        a_runs = with_derived(res.cell_runs(cell), data.metrics)
        b_runs = with_derived(res.cell_runs(partner), data.metrics)
        for m, c in data.columns():
            a, b = paired_values(a_runs, b_runs, c)
            p = paired(a, b, m.positive, m.lower_is_better)
            nan3 = (math.nan,) * 3
            r = (p.estimate, p.lo, p.hi) if m.positive else nan3
            d = nan3 if m.positive else (p.estimate, p.lo, p.hi)
            row = {
                k: study_tables._plain(cell["labels"][k]) for k in study_tables.label_names(study)
            }
            row.update(
                metric=c, metric_name=m.name, positive=m.positive,
                lower_is_better=m.lower_is_better, baseline=meta["baseline"], pairs=p.n,
                n_better=p.n_better, p_value=p.p_value,
                diff_mean=d[0], diff_lo=d[1], diff_hi=d[2],
                ratio_mean=r[0], ratio_lo=r[1], ratio_hi=r[2], reason="",
                scenario_digest=cell["scenario_digest"], spec_key=cell["spec_key"],
                baseline_spec_key=partner["spec_key"],
            )  # fmt: skip
            rows.append(row)
    return pd.DataFrame(rows)


def test_the_interval_quantile_is_scipy_stats_own() -> None:
    from scipy import stats

    from workbench.report.intervals import t_quantile

    for df in (1, 2, 3, 9, 19, 99, 999, 99_999):
        for q in (0.9, 0.95, 0.975, 0.995):
            assert bits(float(t_quantile(q, df))) == bits(float(stats.t.ppf(q, df)))


def test_runs_of_cells_keeps_each_cells_seed_order(study, tmp_path: Path) -> None:
    res, s = study
    cells = [c for c, _ in study_tables.study_cells(res, s)]
    many = res.runs_of_cells(cells)
    for i, cell in enumerate(cells):
        assert list(many[many["cell"] == i]["run_id"]) == list(res.cell_runs(cell)["run_id"])
    assert list(res.cell_runs(cells[0])["seed"]) == [5, 3, 9, 1]
