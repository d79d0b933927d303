"""The CONTRIBUTING recipe for a scenario field that changes the true world, followed to the
letter in a copy of the tree: the field with its range in workbench/sim/scenario.py (and in
LATER_FIELDS, so earlier scenarios keep their digest), read once in `World.of` and applied once
in `advance` (workbench/sim/step_core.py), its entry in the CHANGED table of
tests/test_step_core.py, and docs/reference.md regenerated. Nothing else: both loops then have
the field, bit for bit alike, a bad value is one line naming it, and the docs list it."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from workbench.sim.scenario import builtin_scenario

ROOT = Path(__file__).resolve().parents[1]

# the field: the share of the (clipped) command the thrusters deliver
FIELD = """    thrust_gain: float = spec(
        1.0, doc="share of the clipped command the thrusters deliver", range=Range(0, 2)
    )
"""

CHECK = """
import json
import numpy as np
from workbench.errors import ScenarioError
from workbench.sim.batch import can_batch, run_batch
from workbench.sim.registry import ControllerSpec, make_controller
from workbench.sim.runner import run
from workbench.sim.scenario import builtin_scenario, scenario_from_dict

base = builtin_scenario("paper-case1").with_(duration=2.0, steady_start=1.0)
weak = base.with_(thrust_gain=0.5)
make = lambda: make_controller(ControllerSpec("tdc"))
alone = run(weak, make(), seed=3)
batched = run_batch(weak, make, [3, 4])[0]
names = ("eta", "nu", "tau", "z", "v_hat")
same = all(np.array_equal(getattr(alone, n), getattr(batched, n)) for n in names)
moved = not np.array_equal(run(base, make(), seed=3).eta, alone.eta)
try:
    scenario_from_dict({"base": "paper-case1", "thrust_gain": 3.0})
    error = ""
except ScenarioError as exc:
    error = str(exc)
print(json.dumps({
    "base_digest": base.digest(), "weak_digest": weak.digest(),
    "can_batch": can_batch(weak, make()), "batched": batched.batched,
    "same": same, "moved": moved, "error": error,
}))
"""


def replace_once(path: Path, old: str, new: str) -> None:
    text = path.read_text()
    assert text.count(old) == 1, (path.name, old)
    path.write_text(text.replace(old, new))


def add_the_field(tree: Path) -> None:
    """The recipe's places, each touched once."""
    scenario = tree / "workbench" / "sim" / "scenario.py"
    replace_once(
        scenario,
        "    def __post_init__(self) -> None:\n",
        FIELD + "\n    def __post_init__(self) -> None:\n",
    )
    replace_once(
        scenario,
        '    "measurement": "noisy",\n}',
        '    "measurement": "noisy",\n    "thrust_gain": 1.0,\n}',
    )
    core = tree / "workbench" / "sim" / "step_core.py"
    replace_once(
        core,
        "    bound: float  # |position error| beyond this on any axis: diverged\n",
        "    bound: float  # |position error| beyond this on any axis: diverged\n"
        "    thrust_gain: float  # share of the clipped command delivered\n",
    )
    replace_once(
        core,
        '    measurement: str = "noisy"  #',
        '    thrust_gain: float = 1.0\n    measurement: str = "noisy"  #',
    )
    replace_once(
        core,
        "            measurement=scenario.measurement,\n",
        "            measurement=scenario.measurement,\n"
        "            thrust_gain=float(scenario.thrust_gain),\n",
    )
    replace_once(
        core,
        "            bound=self.divergence_bound,\n",
        "            bound=self.divergence_bound,\n            thrust_gain=self.thrust_gain,\n",
    )
    replace_once(
        core,
        "    b, n_sub, dt, c, sn, tau_max, force, kick, bound = s\n",
        "    b, n_sub, dt, c, sn, tau_max, force, kick, bound, gain = s\n",
    )
    replace_once(
        core,
        "                t = -tau_max\n            if force:\n",
        "                t = -tau_max\n            t = gain * t\n            if force:\n",
    )
    table = tree / "tests" / "test_step_core.py"
    replace_once(
        table,
        '    "measurement": {"measurement": "true"},\n}',
        '    "measurement": {"measurement": "true"},\n    "thrust_gain": {"thrust_gain": 0.5},\n}',
    )


@pytest.mark.slow  # a copy of the tree, the batch kernel compiled in it, two test files
def test_a_scenario_field_is_consumed_once_and_both_loops_have_it(tmp_path: Path) -> None:
    tree = tmp_path / "tree"
    for name in ("controllers", "workbench", "tests", "docs"):
        shutil.copytree(ROOT / name, tree / name, ignore=shutil.ignore_patterns("__pycache__"))
    shutil.copy2(ROOT / "pyproject.toml", tree / "pyproject.toml")
    add_the_field(tree)
    env = {**os.environ, "PYTHONPATH": str(tree)}

    def python(*args: str) -> subprocess.CompletedProcess:
        done = subprocess.run([sys.executable, *args], cwd=tree, env=env, capture_output=True,
                              text=True, timeout=900)  # fmt: skip
        assert done.returncode == 0, done.stdout[-3000:] + done.stderr[-3000:]
        return done

    got = json.loads(python("-c", CHECK).stdout.strip().splitlines()[-1])
    before = builtin_scenario("paper-case1").with_(duration=2.0, steady_start=1.0)
    assert got["base_digest"] == before.digest()  # at its default the field is left out
    assert got["weak_digest"] != got["base_digest"]
    assert got["can_batch"] and got["batched"]  # no loop and no can_batch was touched
    assert got["same"], "the per-seed and the batched loop differ"
    assert got["moved"], "the field changed nothing"
    assert "thrust_gain" in got["error"] and "\n" not in got["error"]

    python("-m", "workbench", "docs")
    assert "`thrust_gain`" in (tree / "docs" / "reference.md").read_text()
    tests = ["tests/test_docs.py", "tests/test_step_core.py", "-k", "up_to_date or per_lane"]
    done = python("-m", "pytest", "-q", "-p", "no:cacheprovider", "-p", "no:xdist", *tests)
    assert "2 passed" in done.stdout, done.stdout[-2000:]
