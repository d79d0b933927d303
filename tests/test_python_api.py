"""The Python API: the documented example runs, and its numbers equal `run --json`'s."""

from __future__ import annotations

import ast
import importlib
import json
import os
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import workbench
from workbench.cli.main import main
from workbench.errors import ScenarioError, UserError
from workbench.sim import isolation

ROOT = Path(__file__).resolve().parent.parent
DOC = ROOT / "docs" / "python-api.md"


def first_python_block(text: str) -> str:
    return re.search(r"```python\n(.*?)```", text, re.S).group(1)


def test_documented_example_runs_and_equals_the_cli(tmp_path: Path, capsys) -> None:
    namespace: dict = {}
    exec(compile(first_python_block(DOC.read_text()), str(DOC), "exec"), namespace)
    capsys.readouterr()
    metrics = namespace["metrics"]
    frame = namespace["frame"]
    toml = tmp_path / "short.toml"
    toml.write_text('base = "paper-case1"\nduration = 20.0\nsteady_start = 10.0\n')
    argv = ["run", "--scenario", str(toml), "--controller", "enkf_tde"]
    argv += ["--controller-opt", "estimator.n_ensemble=50", "--seed", "3", "--json"]
    assert main(argv) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["options"]["estimator_options"]["n_ensemble"] == 50 and out["seed"] == 3
    for key in ("rms_whole_x", "rms_whole_y", "rms_whole_z", "rms_steady_x", "rms_steady_z"):
        assert out["metrics"][key] == metrics[key], key  # bit for bit: the same run
    assert out["metrics"]["effort"] == metrics["effort"]
    # the frame holds the same run: its error column gives the same RMS
    steady = frame["t"] >= 10.0 - 1e-9
    rms = float((frame.loc[steady, "e_y"] ** 2).mean() ** 0.5)
    assert rms == pytest.approx(metrics["rms_steady_y"], rel=1e-12)
    assert len(frame) == 2001 and frame["tau_x"].isna().sum() == 1


def test_overrides_are_checked_like_the_file() -> None:
    sc = workbench.load_scenario("paper-case2", duration=30.0, kp=(1, 2, 3))
    assert sc.duration == 30.0 and sc.kp == (1.0, 2.0, 3.0) and sc.noise_case == 2
    with pytest.raises(ScenarioError, match="duraton.*did you mean 'duration'"):
        workbench.load_scenario("paper-case1", duraton=5.0)
    with pytest.raises(ScenarioError, match=r"T=-1.0: allowed range \(0, 10\] s"):
        workbench.load_scenario("paper-case1", T=-1.0)
    helix = workbench.load_scenario("noise-free", reference={"kind": "helix", "radius": 2.0})
    assert helix.reference.kind == "helix" and helix.reference.radius == 2.0


def test_numpy_numbers_are_numbers_in_overrides() -> None:
    sc = workbench.load_scenario(
        "paper-case1", duration=np.float32(30.0), seed=np.int64(3), kp=(np.int64(1), 2.5, 3)
    )
    assert sc.duration == 30.0 and type(sc.duration) is float and sc.seed == 3
    assert type(sc.seed) is int and sc.kp == (1.0, 2.5, 3.0)
    with pytest.raises(ScenarioError, match="duration=True: expected a number"):
        workbench.load_scenario("paper-case1", duration=True)


def test_run_accepts_names_and_a_failed_controller_does_not_raise() -> None:
    trace = workbench.run("noise-free", "tdc", seed=0)
    assert trace.status == "ok" and trace.metrics()["rms_steady_x"] < 0.01
    bad = workbench.make_controller(
        f"{ROOT / 'tests' / 'helpers' / 'faulty_controllers.py'}:RaiseAtStep"
    )
    failed = workbench.run(
        workbench.load_scenario("noise-free", duration=2.0, steady_start=1.0), bad
    )
    assert failed.status == "failed" and "injected fault" in failed.reason


@pytest.mark.parametrize("budget", ["1", 0, -1, float("nan"), float("inf"), 1e12, True])
def test_a_step_budget_that_is_no_time_is_one_line_never_a_failed_run(budget) -> None:
    """Such a budget used to reach the step timer: every run failed, blaming the controller."""
    short = workbench.load_scenario("noise-free", duration=1.0, steady_start=0.5)
    with pytest.raises(UserError, match=r"step_budget_s=.*: allowed a number of s in \(0, 600\]"):
        workbench.run(short, "tdc", step_budget_s=budget)
    assert workbench.run(short, "tdc", step_budget_s=np.float32(5.0)).status == "ok"


@pytest.mark.parametrize("controller", [5, None, object()])
def test_something_that_is_no_controller_is_one_line(controller) -> None:
    with pytest.raises(UserError, match="expected a registered name"):
        workbench.make_controller(controller)
    short = workbench.load_scenario("noise-free", duration=1.0, steady_start=0.5)
    with pytest.raises(UserError, match="expected a controller"):
        workbench.run(short, controller)


def test_import_is_light_and_names_are_public() -> None:
    code = (
        "import sys, workbench, workbench.cli\n"
        "heavy = [m for m in ('pandas', 'matplotlib', 'scipy.stats') if m in sys.modules]\n"
        "print(heavy, sorted(workbench.__all__))"
    )
    out = subprocess.run(
        [sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, check=True
    ).stdout
    assert out.startswith("[]"), out
    for name in ("load_scenario", "make_controller", "run", "run_study"):
        assert name in workbench.__all__
    with pytest.raises(AttributeError):
        workbench.not_a_name  # noqa: B018


def test_the_old_api_module_still_works_and_names_the_new_place(monkeypatch) -> None:
    monkeypatch.delitem(sys.modules, "workbench.cli.api", raising=False)
    with pytest.warns(DeprecationWarning, match=r"import workbench\.api"):
        old = importlib.import_module("workbench.cli.api")
    assert (old.load_scenario, old.make_controller, old.run) == (
        workbench.load_scenario,
        workbench.make_controller,
        workbench.run,
    )


UNGUARDED = """
from workbench.study.api import run_study

study = {
    "title": "t", "seeds": 1,
    "scenario": [{"label": "a", "base": "paper-case1", "duration": 1.0, "steady_start": 0.5}],
    "controller": [{"label": "TDC", "name": "tdc"}, {"label": "L", "name": "linear"}],
}
runs = run_study(study, jobs=2)
"""


def test_run_study_with_workers_unguarded_in_a_script_is_one_clear_error(tmp_path: Path) -> None:
    script = tmp_path / "my_study.py"
    script.write_text(UNGUARDED)
    proc = subprocess.run(
        [sys.executable, str(script)],
        cwd=tmp_path,
        capture_output=True,
        text=True,
        timeout=120,
        env={**os.environ, "PYTHONPATH": str(ROOT)},
    )
    assert proc.returncode == 1
    last = proc.stderr.strip().splitlines()[-1]
    assert "UserError" in last and f"{script}, line 9" in last, proc.stderr
    assert 'if __name__ == "__main__":' in last
    assert "bootstrapping phase" not in proc.stderr  # no worker was started


@pytest.mark.parametrize(
    ("text", "guarded"),
    [
        ('if __name__ == "__main__":\n    pass\n', True),
        ('if "__main__" == __name__:\n    pass\n', True),
        ('if __name__ != "__main__":\n    pass\n', False),
        ("main()\n", False),
    ],
)
def test_the_main_guard_is_recognised(text: str, guarded: bool) -> None:
    node = ast.parse(text).body[0]
    assert isolation._is_main_guard(node) is guarded
