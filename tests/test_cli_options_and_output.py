"""The researcher's daily loop on the command line: --json, .csv traces, --debug anywhere,
NAME.key=value options, did-you-mean suggestions and progress lines for logs."""

from __future__ import annotations

import io
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from tests.helpers import FAULTY
from workbench.cli.controller_args import option_texts
from workbench.cli.main import main, split_debug
from workbench.cli.run_flags import LineProgress
from workbench.errors import UserError
from workbench.sim.trace import Trace

ROOT = Path(__file__).resolve().parent.parent


def short(tmp_path: Path) -> str:
    toml = tmp_path / "short.toml"
    toml.write_text('base = "paper-case1"\nduration = 2.0\nsteady_start = 1.0\n')
    return str(toml)


def test_run_json_is_one_object_with_metrics_and_options(tmp_path: Path, capsys) -> None:
    argv = ["run", "--scenario", short(tmp_path), "--controller", "tdc", "--seed", "4"]
    assert main([*argv, "--controller-opt", "estimator=kf", "--json"]) == 0
    out = capsys.readouterr().out
    assert len(out.strip().splitlines()) == 1
    data = json.loads(out)
    assert data["options"]["estimator"] == "kf" and "reading" in data["options"]
    assert data["options"]["estimator_options"] == {"forecast": "tde"}  # defaults included
    assert data["seed"] == 4 and data["status"] == "ok" and data["controller"] == "tdc"
    assert data["metrics"]["rms_whole_x"] > 0 and data["metrics"]["n_steps"] == 200
    assert main([*argv, "--controller-opt", "estimator=raw", "--json"]) == 0
    other = json.loads(capsys.readouterr().out)
    assert other["metrics"]["rms_whole_x"] != data["metrics"]["rms_whole_x"]


def test_run_json_nan_is_null(tmp_path: Path, capsys) -> None:
    toml = tmp_path / "s.toml"
    toml.write_text('base = "noise-free"\nduration = 1.0\nsteady_start = 0.9\n')
    ctl = f"{FAULTY}:RaiseAtStep"  # fails at step 50 (t = 0.5 s): the steady window is empty
    assert main(["run", "--scenario", str(toml), "--controller", ctl, "--json"]) == 1
    data = json.loads(capsys.readouterr().out)
    assert data["status"] == "failed" and data["metrics"]["rms_steady_x"] is None


def test_run_out_csv_and_npz(tmp_path: Path, capsys) -> None:
    argv = ["run", "--scenario", short(tmp_path), "--controller", "linear", "--seed", "1"]
    assert main([*argv, "--out", str(tmp_path / "t.csv")]) == 0
    assert main([*argv, "--out", str(tmp_path / "t.npz")]) == 0
    frame = pd.read_csv(tmp_path / "t.csv")
    trace = Trace.load(tmp_path / "t.npz")
    assert len(frame) == len(trace.t) == 201
    np.testing.assert_allclose(frame["tau_y"].to_numpy()[:-1], trace.tau[:, 1], rtol=1e-15)
    np.testing.assert_allclose(frame["e_z"], trace.eta_r[:, 2] - trace.eta[:, 2], rtol=1e-15)
    assert main([*argv, "--out", str(tmp_path / "t.txt")]) == 2
    assert "--out" in capsys.readouterr().err


def test_debug_is_accepted_after_the_command() -> None:
    assert split_debug(["run", "--controller", "tdc", "--debug"]) == (
        ["run", "--controller", "tdc"],
        True,
    )
    assert split_debug(["--debug", "list"]) == (["list"], True)
    assert split_debug(["list"]) == (["list"], False)


def test_debug_prints_the_stored_traceback_of_a_failed_run(tmp_path, capsys) -> None:
    # a controller from a file runs in a child process: the traceback printed is the one its
    # trace brought back (the runner keeps it), not one made here
    argv = ["run", "--scenario", short(tmp_path), "--controller", f"{FAULTY}:RaiseAtStep"]
    assert main(argv) == 1
    assert 'raise RuntimeError("injected fault")' not in capsys.readouterr().err
    assert main([*argv, "--debug"]) == 1
    err = capsys.readouterr().err
    assert 'faulty_controllers.py", line' in err and 'raise RuntimeError("injected fault")' in err


def test_debug_anywhere_shows_a_user_error_traceback(capsys) -> None:
    assert main(["run", "--controller", "nope", "--debug"]) == 2
    err = capsys.readouterr().err
    assert "Traceback" in err and err.strip().splitlines()[-1].startswith("error: ")


@pytest.mark.parametrize(
    "argv, words",
    [
        (["run", "--controller", "tdcc"], "did you mean 'tdc'"),
        (["run", "--scenario", "paper-case4", "--controller", "tdc"], "did you mean 'paper-case"),
        (["run", "--controller", "tdc", "--controller-opt", "estimater=kf"], "'estimator'"),
        (
            ["run", "--controller", f"{ROOT}/examples/sliding_mode.py:SlidingMode"]
            + ["--controller-opt", "lamda=1"],
            "did you mean 'lam'",
        ),
        (["compare", "--only", "tabel3"], "did you mean 'table3'"),
    ],
)
def test_did_you_mean(argv, words, tmp_path, capsys) -> None:
    if argv[0] == "compare":
        argv = [*argv, "--out", str(tmp_path / "r")]
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and words in err[0], err


def test_scenario_key_did_you_mean(tmp_path, capsys) -> None:
    (tmp_path / "s.toml").write_text("duraton = 5.0\n")
    assert main(["run", "--scenario", str(tmp_path / "s.toml"), "--controller", "tdc"]) == 2
    assert "did you mean 'duration'" in capsys.readouterr().err


def test_controller_opt_addresses_one_controller() -> None:
    texts = ["enkf_tde.n_ensemble=50", "tdc.estimator=kf"]
    assert option_texts(texts, ["tdc", "enkf_tde"]) == {
        "tdc": {"estimator": "kf"},
        "enkf_tde": {"n_ensemble": "50"},
    }
    assert option_texts(["n_ensemble=50"], ["enkf_tde"]) == {"enkf_tde": {"n_ensemble": "50"}}
    with pytest.raises(UserError, match="2 controllers given.*NAME.n_ensemble=50"):
        option_texts(["n_ensemble=50"], ["tdc", "enkf_tde"])
    with pytest.raises(UserError, match="did you mean 'enkf_tde'"):
        option_texts(["enkf_tdee.n_ensemble=50"], ["tdc", "enkf_tde"])


def test_compare_applies_named_options_to_that_controller_only(tmp_path) -> None:
    from workbench.cli.compare import _settings, build_plan, load_config
    from workbench.cli.main import build_parser

    args = build_parser().parse_args(
        ["compare", "--quick", "--controller", "tdc", "--controller", "enkf_tde"]
        + ["--controller-opt", "enkf_tde.estimator.n_ensemble=7", "--out", str(tmp_path / "r")]
    )
    config = load_config(None)
    settings, beyond = _settings(args, config)
    plan, _, _ = build_plan(args, config, settings, beyond)
    options = {spec.name: spec.options for spec in plan.extra}
    assert options == {"tdc": {}, "enkf_tde": {"estimator_options": {"n_ensemble": 7}}}


def test_line_progress_every_tenth_or_interval() -> None:
    now = [0.0]
    stream = io.StringIO()
    bar = LineProgress(100, stream, interval_s=30.0, clock=lambda: now[0])
    for _ in range(25):
        now[0] += 0.1
        bar.update(1)
    lines = stream.getvalue().splitlines()
    assert [line.split()[1] for line in lines] == ["10/100", "20/100"]
    now[0] += 31.0  # a slow run: a line after 30 s even without a new tenth
    bar.update(1)
    assert stream.getvalue().splitlines()[-1].startswith("compare: 26/100 runs (26%)")
    assert len(stream.getvalue().splitlines()) == 3


def test_a_controller_that_prints_cannot_spoil_run_json(short_toml: Path) -> None:
    """Python prints and writes to descriptor 1 in __init__, reset and step go to stderr."""
    cmd = [sys.executable, "-m", "workbench", "run", "--scenario", str(short_toml)]
    cmd += ["--controller", f"{FAULTY}:Chatty", "--json"]
    proc = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert json.loads(proc.stdout)["status"] == "ok"
    for said in ("chatty: built", "chatty: reset", "chatty: step 0"):
        assert said in proc.stderr and said not in proc.stdout


def test_a_controller_that_prints_in_a_study_worker_writes_to_stderr(tmp_path: Path) -> None:
    study = tmp_path / "s.toml"
    study.write_text(
        'title = "t"\nseeds = 1\n[[scenario]]\nlabel = "a"\nbase = "paper-case1"\n'
        'duration = 1.0\nsteady_start = 0.5\n[[controller]]\nlabel = "c"\n'
        f'name = "{FAULTY}:Chatty"\n'
    )
    cmd = [sys.executable, "-m", "workbench", "study", str(study), "--no-timing", "--jobs", "1"]
    proc = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=180)
    assert proc.returncode == 0, proc.stderr
    assert "chatty" not in proc.stdout and "chatty: step 0" in proc.stderr
