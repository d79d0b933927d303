"""The CONTRIBUTING recipe for a built-in metric, followed to the letter in a copy of the tree:
its columns in `group_metrics` (workbench/sim/metric_defs.py) and its `Metric` in the built-ins
(workbench/study/metric_registry.py), nothing else; a study that names it then shows it, with
the same values from the per-seed and the batched loop."""

from __future__ import annotations

import csv
import os
import shutil
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

COLUMNS_AT = '    out["chattering"] = [float(x) for x in chatter]\n'
COLUMNS = '    out["peak_command"] = [float(x) for x in np.abs(tau).max(axis=(0, 1))] if len(tau) else [math.nan] * seeds\n'  # noqa: E501
DECLARATION_AT = "    return {x.name: x for x in m}\n"
DECLARATION = '    m.append(Metric("peak_command", "N", description="largest |tau| on any axis"))\n'

STUDY = """title = "recipe metric"
seeds = 2
baseline = "TDC"
metrics = ["rms_steady", "peak_command"]
[[scenario]]
label = "case 1"
base = "paper-case1"
duration = 2.0
steady_start = 1.0
[[controller]]
label = "TDC"
name = "tdc"
"""


def insert_after(path: Path, anchor: str, text: str) -> None:
    source = path.read_text()
    assert source.count(anchor) == 1, anchor
    path.write_text(source.replace(anchor, anchor + text))


def study(tree: Path, tmp_path: Path, name: str, *flags: str) -> Path:
    out = tmp_path / name
    env = {**os.environ, "PYTHONPATH": str(tree)}
    cmd = [sys.executable, "-m", "workbench", "study", str(tmp_path / "study.toml")]
    cmd += ["--no-timing", "--jobs", "1", "--out", str(out), *flags]
    result = subprocess.run(cmd, cwd=tmp_path, env=env, capture_output=True, text=True, timeout=600)
    assert result.returncode == 0, result.stderr
    return out


def peaks(out: Path) -> dict[tuple[str, str], float]:
    with (out / "data" / "runs.csv").open() as f:
        rows = [r for r in csv.DictReader(f) if r["controller"] != "zero_force"]
    return {(r["controller"], r["seed"]): float(r["peak_command"]) for r in rows}


def test_a_builtin_metric_touches_two_places(tmp_path: Path) -> None:
    tree = tmp_path / "tree"
    for name in ("controllers", "workbench"):
        shutil.copytree(ROOT / name, tree / name, ignore=shutil.ignore_patterns("__pycache__"))
    insert_after(tree / "workbench" / "sim" / "metric_defs.py", COLUMNS_AT, COLUMNS)
    registry = tree / "workbench" / "study" / "metric_registry.py"
    source = registry.read_text()
    assert source.count(DECLARATION_AT) == 1
    registry.write_text(source.replace(DECLARATION_AT, DECLARATION + DECLARATION_AT))
    (tmp_path / "study.toml").write_text(STUDY)
    batched = study(tree, tmp_path, "batched")
    serial = study(tree, tmp_path, "serial", "--no-batch")
    got = peaks(batched)
    assert len(got) == 2 and all(v > 0 for v in got.values())
    assert got == peaks(serial)  # both loops' rows, bit for bit
    with (batched / "tables" / "study_summary.csv").open() as f:
        summary = list(csv.DictReader(f))
    assert [r["controller"] for r in summary] == ["TDC"]
    assert all(float(r["peak_command_mean"]) > 0 for r in summary)
    assert "peak_command" in (batched / "index.html").read_text()
