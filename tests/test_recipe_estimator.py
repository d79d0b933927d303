"""The recipe for a new estimator (docs/adding-an-estimator.md) is true: in a copy of the tree,
the documented file plus the documented registration line, and nothing else, give an estimator
that works with every law, per seed and batched, its own option set through estimator_options."""

from __future__ import annotations

import json
import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
DOC = ROOT / "docs" / "adding-an-estimator.md"
FILE_MARK = "# controllers/alpha_filter.py\n"
LINE_MARK = "# controllers/estimator_registry.py, one line in BUILTINS:\n"
BUILTINS_OPEN = "BUILTINS: dict[str, tuple[str, str]] = {\n"

CHECK = r"""
import json, sys
import numpy as np
from controllers.base import ControllerError
from workbench.cli.main import main
from workbench.sim.batch import run_batch
from workbench.sim.registry import ControllerSpec, controller_entries, make_controller
from workbench.sim.runner import run
from workbench.sim.scenario import builtin_scenario

import controllers
entries = controller_entries(["examples/sliding_mode.py:SlidingMode"])
out = {"runs": [], "where": controllers.__file__}
for estimator in ("alpha", "alpha_serial"):
    for law in ("tdc", "linear", "mpc", "sliding_mode"):
        name = "paper-case1-mpc" if law == "mpc" else "paper-case1"
        scenario = builtin_scenario(name).with_(duration=2.0, steady_start=1.0)
        def make(alpha=0.3):
            options = {"estimator": estimator, "estimator_options": {"alpha": alpha}}
            return make_controller(ControllerSpec(law, options), entries)
        serial = [run(scenario, make(), seed) for seed in (0, 1)]
        batched = run_batch(scenario, make, [0, 1])
        other = run(scenario, make(0.9), 0)
        same = all(
            np.array_equal(getattr(s, a), getattr(b, a))
            for s, b in zip(serial, batched) for a in ("eta", "tau", "v_hat", "eta_hat")
        )
        out["runs"].append({
            "law": law, "estimator": estimator, "same": same,
            "status": sorted({t.status for t in serial + batched}),
            "batched": [t.batched for t in batched],
            "alpha": serial[0].controller_options["estimator_options"]["alpha"],
            "alpha_matters": not np.array_equal(serial[0].v_hat, other.v_hat),
        })
try:
    bad = {"estimator": "alpha", "estimator_options": {"alpha": 2}}
    make_controller(ControllerSpec("tdc", bad))
except ControllerError as exc:
    out["error"] = str(exc)
with open("short.toml", "w") as f:
    f.write('base = "paper-case1"\nduration = 2.0\nsteady_start = 1.0\n')
out["cli"] = main([
    "run", "--scenario", "short.toml", "--controller", "mpc", "--controller-opt",
    "estimator=alpha", "--controller-opt", "estimator.alpha=0.3", "--json",
])
print("RESULT " + json.dumps(out))
"""


def blocks(text: str) -> list[str]:
    return re.findall(r"```python\n(.*?)```", text, re.S)


def documented() -> tuple[str, str]:
    """The estimator file and the registration line, exactly as the docs give them."""
    found = blocks(DOC.read_text())
    (file_text,) = [b[len(FILE_MARK) :] for b in found if b.startswith(FILE_MARK)]
    (line_block,) = [b[len(LINE_MARK) :] for b in found if b.startswith(LINE_MARK)]
    (line,) = [x for x in line_block.splitlines() if x.strip()]
    return file_text, line


def test_a_new_estimator_built_from_the_docs_alone_works_with_every_law(tmp_path: Path) -> None:
    for part in ("controllers", "workbench", "examples"):
        shutil.copytree(ROOT / part, tmp_path / part, ignore=shutil.ignore_patterns("__pycache__"))
    shutil.copy(ROOT / "pyproject.toml", tmp_path / "pyproject.toml")
    file_text, line = documented()
    # the recipe: one file in controllers/ and one line in BUILTINS, nothing in any law
    (tmp_path / "controllers" / "alpha_filter.py").write_text(file_text)
    # the same file without its optional batch version, under another name
    serial = "\n".join(x for x in file_text.splitlines() if "batch_class = " not in x)
    serial = serial.replace('name = "alpha"', 'name = "alpha_serial"')
    assert serial != file_text and "batch_class" not in serial.split("class AlphaFilter")[1]
    (tmp_path / "controllers" / "alpha_serial.py").write_text(serial + "\n")
    registry = tmp_path / "controllers" / "estimator_registry.py"
    text = registry.read_text()
    assert text.count(BUILTINS_OPEN) == 1
    extra = line.replace('"alpha"', '"alpha_serial"').replace("alpha_filter", "alpha_serial")
    registry.write_text(text.replace(BUILTINS_OPEN, f"{BUILTINS_OPEN}{line}\n{extra}\n"))

    env = {**os.environ, "PYTHONPATH": str(tmp_path)}
    done = subprocess.run(
        [sys.executable, "-c", CHECK], cwd=tmp_path, env=env, capture_output=True, text=True,
        timeout=600,
    )  # fmt: skip
    assert done.returncode == 0, done.stderr[-3000:]
    result = json.loads(done.stdout.split("RESULT ", 1)[1])
    assert Path(result["where"]).is_relative_to(tmp_path)  # the copy, not this checkout
    for r in result["runs"]:
        assert r["status"] == ["ok"] and r["same"], r  # batched equals per seed, bit for bit
        assert r["alpha"] == 0.3 and r["alpha_matters"], r  # its own option reached it
        batches = r["estimator"] == "alpha" and r["law"] in ("tdc", "linear")
        assert r["batched"] == [batches, batches], r  # per seed without a batch version
    assert len(result["runs"]) == 8
    assert result["error"] == (
        "controller tdc: estimator alpha: option estimator_options.alpha=2.0 out of range; "
        "allowed: (0, 1]"
    )
    assert result["cli"] == 0

    listing = subprocess.run(
        [sys.executable, "-m", "workbench", "list", "--verbose"],
        cwd=tmp_path, env=env, capture_output=True, text=True, timeout=300,
    )  # fmt: skip
    estimators = listing.stdout[listing.stdout.index("\nEstimators") :]
    alpha = estimators[estimators.index("  alpha ") : estimators.index("  alpha_serial ")]
    assert "batch version: yes" in alpha and "alpha " in alpha.split("its options")[1]
    assert "batch version: no" in estimators[estimators.index("  alpha_serial ") :]
