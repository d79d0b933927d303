"""The benchmark produces every section it promises (its numbers are not asserted: noisy)."""

from __future__ import annotations

import json

import pytest

from workbench.cli.bench import SECTIONS, markdown
from workbench.cli.main import main


def test_bench_quick_writes_json_and_markdown(tmp_path, capsys):
    out = tmp_path / "bench.json"
    every = ",".join(s for s in SECTIONS if s != "scale")  # scale: its own test (slow)
    assert main(["bench", "--quick", "--repeats", "1", "--sections", every, "--out", str(out)]) == 0
    result = json.loads(out.read_text())
    assert {"machine", "runs", "plant", "estimators", "mpc", "targets"} <= set(result)
    names = {row["controller"] for row in result["runs"]}
    assert {"linear", "tdc", "kf_tde", "enkf_tde (N=100, fast)"} <= names
    estimators = {row["estimator"] for row in result["estimators"]}
    assert any("filterpy" in e for e in estimators) and any("reference" in e for e in estimators)
    assert all(row["median_us"] > 0 for row in result["runs"])
    assert result["machine"]["cores"] >= 1
    assert (tmp_path / "bench.md").read_text() == markdown(result)
    timed = {row["controller"].split(" ")[0] for row in result["timing"] if row["status"] == "ok"}
    assert {"linear", "tdc", "kf_tde", "enkf_tde", "mpc"} <= timed  # every built-in
    row = next(r for r in result["timing"] if r["controller"] == "tdc")
    assert row["wall_median_us"] <= row["wall_p95_us"] <= row["wall_p99_us"] <= row["wall_max_us"]
    assert row["cpu_median_us"] > 0
    peers = " ".join(p["peer"] for p in result["peers"])
    assert "filterpy" in peers and "reference" in peers and "cvxpy" in peers
    assert all(p["median_ratio"] > 0 for p in result["peers"])
    assert result["startup"]["run_tdc_paper_case1_s"] > 0
    batch = result["batch"]
    assert [row["seeds"] for row in batch["many"]] == [100, 10]  # --quick: a tenth
    assert all(row["speedup_wall"] > 0 for row in batch["cell"])
    assert "Batched Monte Carlo" in markdown(result)


def test_bench_runs_only_the_sections_asked_for(tmp_path):
    out = tmp_path / "bench.json"
    assert main(["bench", "--quick", "--sections", "plant", "--out", str(out)]) == 0
    result = json.loads(out.read_text())
    assert "plant" in result and not {"runs", "timing", "mpc"} & set(result)
    assert main(["bench", "--sections", "plant,nope"]) == 2


def test_bench_rejects_bad_repeats(capsys):
    assert main(["bench", "--repeats", "0"]) == 2
    assert "--repeats=0" in capsys.readouterr().err
    assert main(["bench", "--enkf-seeds", "0"]) == 2
    assert "--enkf-seeds=0: allowed integers 1..100000" in capsys.readouterr().err


@pytest.mark.slow  # three whole studies in fresh processes, one on a Dask cluster
@pytest.mark.serial  # that cluster's processes and connection timeouts
def test_bench_scale_section_times_a_big_study_and_checks_dask_rows(tmp_path):
    out = tmp_path / "bench.json"
    assert main(["bench", "--quick", "--sections", "scale", "--out", str(out)]) == 0
    scale = json.loads(out.read_text())["scale"]
    assert scale["runs"] == scale["cells"] * scale["seeds"] > scale["small_runs"]
    assert scale["wall_s"] > 0 and scale["peak_rss_mb"] > 0
    assert scale["dask"]["identical"] is True
    assert scale["dask"]["study_rows"] == scale["runs"]  # the reference's rows counted apart
    assert scale["dask"]["rows_compared"] > scale["runs"]
    assert "A big study" in (tmp_path / "bench.md").read_text()
