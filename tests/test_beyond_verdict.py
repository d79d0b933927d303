"""The compare report's beyond-the-paper grids that hold TDC get the study verdict against TDC
on the steady 3-D RMS: on the session's `compare --quick` (tests/conftest.py, read-only), every
number of each grid's verdict table equals an independent computation from data/runs.csv and
scipy.stats, and the page holds each grid's verdict and forest plot (the same verdict on
planted rows: tests/test_verdict.py)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from scipy import stats

from tests.test_verdict import hand_holm

AXES = ("x", "y", "z")


def steady_3d(runs: pd.DataFrame) -> np.ndarray:
    return np.sqrt(sum(runs[f"rms_steady_{a}"].astype(float) ** 2 for a in AXES)).to_numpy()


def test_each_grid_verdict_equals_an_independent_computation(quick: Path) -> None:
    tables = sorted((quick / "tables").glob("beyond_*_verdict.csv"))
    assert tables, "no beyond-the-paper grid has a verdict"
    runs = pd.read_csv(quick / "data" / "runs.csv")
    ok = runs[runs["status"] == "ok"]
    html = (quick / "index.html").read_text()
    for path in tables:
        grid = path.stem.removesuffix("_verdict")
        assert f'id="verdict-{grid}"' in html and f'id="forest-plot-{grid}"' in html
        assert (quick / "figures" / f"{grid}_forest.svg").is_file()
        table = pd.read_csv(path)
        assert len(table) and (table["metric"] == "rms_steady_3d").all()
        assert (table["baseline"] == "TDC").all() and (table["scale"] == "ratio").all()
        for _, row in table.iterrows():
            cell = ok[ok["scenario_digest"] == row["scenario_digest"]]
            a = cell[cell["spec_key"] == row["spec_key"]].drop_duplicates("seed")
            b = cell[cell["spec_key"] == row["baseline_spec_key"]].drop_duplicates("seed")
            seeds = sorted(set(a["seed"]) & set(b["seed"]))
            x = steady_3d(a.set_index("seed").loc[seeds])
            y = steady_3d(b.set_index("seed").loc[seeds])
            logs = np.log(x) - np.log(y)
            assert row["pairs"] == len(seeds) >= 1, (grid, row["controller"])
            assert row["wins"] == int(np.sum(x < y))
            assert row["estimate"] == pytest.approx(math.exp(logs.mean()), rel=1e-9)
            if len(seeds) < 2:  # a run of the pair diverged: no spread, no interval, no test
                assert math.isnan(row["lo"]) and math.isnan(row["p"])
            elif logs.std() > 0:
                half = stats.t.ppf(0.975, len(x) - 1) * logs.std(ddof=1) / math.sqrt(len(x))
                assert row["lo"] == pytest.approx(math.exp(logs.mean() - half), rel=1e-9)
                assert row["hi"] == pytest.approx(math.exp(logs.mean() + half), rel=1e-9)
                expected = stats.ttest_rel(np.log(x), np.log(y)).pvalue
                assert row["p"] == pytest.approx(expected, rel=1e-9)
        tested = table[table["p"].notna()]  # Holm over the comparisons that have a test
        assert tested["p_holm"].to_numpy() == pytest.approx(hand_holm(tested["p"].to_numpy()))
        assert table.loc[table["p"].isna(), "p_holm"].isna().all()
