"""The benchmark produces every section it promises (its numbers are not asserted: noisy)."""

from __future__ import annotations

import json

from workbench.cli.bench import markdown
from workbench.cli.main import main


def test_bench_quick_writes_json_and_markdown(tmp_path, capsys):
    out = tmp_path / "bench.json"
    assert main(["bench", "--quick", "--repeats", "1", "--out", str(out)]) == 0
    result = json.loads(out.read_text())
    assert {"machine", "runs", "plant", "estimators", "mpc", "targets"} <= set(result)
    names = {row["controller"] for row in result["runs"]}
    assert {"linear", "tdc", "kf_tde", "enkf_tde (N=100, fast)"} <= names
    estimators = {row["estimator"] for row in result["estimators"]}
    assert any("filterpy" in e for e in estimators) and any("reference" in e for e in estimators)
    assert all(row["median_us"] > 0 for row in result["runs"])
    assert result["machine"]["cores"] >= 1
    assert (tmp_path / "bench.md").read_text() == markdown(result)
    batch = result["batch"]
    assert [row["seeds"] for row in batch["many"]] == [100, 10]  # --quick: a tenth
    assert all(row["speedup_wall"] > 0 for row in batch["cell"])
    assert "Batched Monte Carlo" in markdown(result)


def test_bench_rejects_bad_repeats(capsys):
    assert main(["bench", "--repeats", "0"]) == 2
    assert "--repeats=0" in capsys.readouterr().err
    assert main(["bench", "--enkf-seeds", "0"]) == 2
    assert "--enkf-seeds=0: allowed integers 1..100000" in capsys.readouterr().err
