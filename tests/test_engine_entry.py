"""One engine entry point: every command and the Python API run cells through `run_engine`
with one settings object; an output directory is never replaced by another report, never
written by two processes at once, and resolved before user code runs."""

from __future__ import annotations

import contextlib
import io
import json
import math
import os
import re
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pandas as pd
import pytest

from workbench.cli.main import main
from workbench.errors import UserError
from workbench.study import engine
from workbench.study.outdir import OutputInUse, OutputOwned, Owner, claim, writer_lock
from workbench.study.settings import RunSettings, run_settings
from workbench.study.studyfile_expand import REFERENCE

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
FAULTY = HERE / "helpers" / "faulty_controllers.py"


def run_cli(argv: list[str]) -> tuple[int, str, str]:
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(out):
        rc = main(argv)
    return rc, out.getvalue(), err.getvalue()


def write_study(path: Path, title: str = "tiny", controller: str = "tdc", seeds: int = 2) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(
        textwrap.dedent(
            f"""
            title = "{title}"
            seeds = {seeds}
            [[scenario]]
            label = "short"
            base = "paper-case1"
            duration = 1.0
            steady_start = 0.5
            [[controller]]
            label = "C"
            name = "{controller}"
            """
        )
    )
    return path


# --- one settings object, one check ---------------------------------------------------------------


def test_every_entry_point_hands_the_same_settings_to_the_engine(tmp_path, monkeypatch) -> None:
    """compare, study and run_study: the same flags give the same RunSettings, and each flag
    reaches the engine."""
    seen: list[RunSettings] = []

    def fake_engine(job, settings, **_):
        seen.append(settings)
        raise UserError("stopped before any run")

    monkeypatch.setattr("workbench.study.api.run_engine", fake_engine)
    monkeypatch.setattr("workbench.cli.compare.run_engine", fake_engine)
    study = write_study(tmp_path / "s.toml")
    out = tmp_path / "out"
    flags = ["--seeds", "3", "--jobs", "2", "--run-deadline-s", "7", "--step-budget-ms", "40"]
    flags += ["--timing-reps", "2", "--no-batch", "--resume", "--force", "--quick"]
    flags += ["--out", str(out)]
    for argv in (["compare", *flags], ["study", str(study), *flags]):
        rc, _, err = run_cli(argv)
        assert rc == 2 and "stopped before any run" in err
    from workbench.study.api import run_study

    with pytest.raises(UserError, match="stopped before any run"):
        run_study(
            study, seeds=3, jobs=2, quick=True, out=out, run_deadline_s=7, step_budget_ms=40,
            timing_reps=2, batch=False, resume=True, force=True,
        )  # fmt: skip
    expected = RunSettings(
        out=out.resolve(), seeds=3, quick=True, jobs=2, run_deadline_s=7.0,
        step_budget_ms=40.0, batch=False, timing_reps=2, resume=True, force=True,
    )  # fmt: skip
    assert seen == [expected] * 3


@pytest.mark.parametrize(
    ("key", "value", "allowed"),
    [
        ("jobs", 0, "1..256"),
        ("jobs", 2.5, "1..256"),
        ("run_deadline_s", 0, "seconds in (0"),
        ("run_deadline_s", float("nan"), "seconds in (0"),
        ("step_budget_ms", 1e15, "at most the run deadline"),
        ("step_budget_ms", "1", "ms"),
        ("timing_reps", 0, "1..100"),
        ("seeds", -1, "1..5"),
    ],
)
def test_a_bad_setting_is_one_line_naming_it_the_same_everywhere(
    tmp_path, key, value, allowed
) -> None:
    with pytest.raises(UserError, match=rf"^{key}=.*{re.escape(allowed)}") as api_err:
        run_settings(out=tmp_path, seeds_max=5, **{key: value})
    assert "\n" not in str(api_err.value)
    flag = "--" + key.replace("_", "-")
    with pytest.raises(UserError, match=rf"^{flag}=.*{re.escape(allowed)}"):
        run_settings(out=tmp_path, seeds_max=5, cli=True, **{key: value})


def test_a_list_of_seeds_as_the_seed_count_says_where_a_list_goes(tmp_path) -> None:
    with pytest.raises(UserError, match=r"seeds=\[3, 7\]: allowed a count 1..5 .*`seeds` key"):
        run_settings(out=tmp_path, seeds_max=5, seeds=[3, 7])


def test_numpy_integers_are_accepted_as_settings(tmp_path) -> None:
    import numpy as np

    assert run_settings(out=tmp_path, seeds_max=5, jobs=np.int64(2), seeds=np.int32(3)).jobs == 2


def test_the_output_path_is_resolved_before_any_user_code(tmp_path, monkeypatch) -> None:
    """A controller that changes the working directory cannot move the report."""
    ctrl = tmp_path / "wander.py"
    ctrl.write_text(
        textwrap.dedent(
            f"""
            import os
            import numpy as np

            class Wander:
                name = "wander"
                def reset(self, ctx):
                    os.chdir({str(tmp_path / "elsewhere")!r})
                def step(self, obs):
                    return np.zeros(3)
            """
        )
    )
    (tmp_path / "elsewhere").mkdir()
    study = write_study(tmp_path / "s.toml", controller="wander.py:Wander")
    monkeypatch.chdir(tmp_path)
    rc, _, err = run_cli(["study", "s.toml", "--out", "rel", "--jobs", "1", "--no-timing"])
    assert rc == 0, err
    assert (tmp_path / "rel" / "index.html").is_file()
    assert (tmp_path / "rel" / "data" / "runs.csv").is_file()
    assert not (tmp_path / "elsewhere" / "rel").exists()
    assert study.is_file()


# --- no report replaced by another ----------------------------------------------------------------


def _fake_compare_report(out: Path) -> None:
    (out / "data").mkdir(parents=True)
    manifest = {"experiments": [], "studies": [{"name": "paper", "section": "paper"}]}
    (out / "data" / "manifest.json").write_text(json.dumps(manifest))
    (out / "index.html").write_text("the paper's report")


def test_a_study_never_replaces_the_paper_report_without_force(tmp_path) -> None:
    out = tmp_path / "reports"
    _fake_compare_report(out)
    study = write_study(tmp_path / "s.toml")
    rc, _, err = run_cli(["study", str(study), "--out", str(out), "--no-timing"])
    assert rc == 2
    assert "holds the paper's compare report" in err and "--force" in err
    assert (out / "index.html").read_text() == "the paper's report"
    assert not (out / ".lock").exists()  # refused before anything was made there
    rc, _, err = run_cli(["study", str(study), "--out", str(out), "--no-timing", "--force"])
    assert rc == 0, err
    assert "replaced the paper's compare report" in err
    assert "tiny" in (out / "index.html").read_text()


def test_the_committed_report_is_refused_to_a_study(tmp_path) -> None:
    study = write_study(tmp_path / "s.toml")
    before = (ROOT / "reports" / "index.html").read_bytes()
    rc, _, err = run_cli(["study", str(study), "--out", str(ROOT / "reports"), "--no-timing"])
    assert rc == 2 and "refusing to replace" in err
    assert (ROOT / "reports" / "index.html").read_bytes() == before


def test_two_studies_with_one_name_in_two_folders_get_two_reports(tmp_path) -> None:
    a = write_study(tmp_path / "a" / "s.toml", title="first")
    b = write_study(tmp_path / "b" / "s.toml", title="second")
    for path in (a, b):
        rc, _, err = run_cli(["study", str(path), "--no-timing", "--jobs", "1"])
        assert rc == 0, err
    assert "first" in (tmp_path / "a" / "s.report" / "index.html").read_text()
    assert "second" in (tmp_path / "b" / "s.report" / "index.html").read_text()
    # and one study's directory is not another's
    rc, _, err = run_cli(["study", str(b), "--out", str(tmp_path / "a" / "s.report")])
    assert rc == 2 and "holds the study 'first'" in err


def test_a_directory_with_other_files_is_not_written_without_force(tmp_path) -> None:
    (tmp_path / "mine").mkdir()
    (tmp_path / "mine" / "thesis.tex").write_text("precious")
    with pytest.raises(OutputOwned, match="not a workbench report"):
        claim(tmp_path / "mine", Owner("compare"), force=False)
    claim(tmp_path / "mine", Owner("compare"), force=True)
    assert (tmp_path / "mine" / "thesis.tex").read_text() == "precious"


# --- one writer at a time -------------------------------------------------------------------------

HOLD = """
import sys, time
from pathlib import Path
from workbench.study.outdir import writer_lock
with writer_lock(Path(sys.argv[1])):
    Path(sys.argv[2]).touch()
    time.sleep(60)
"""


def _holder(out: Path, ready: Path) -> subprocess.Popen:
    proc = subprocess.Popen([sys.executable, "-c", HOLD, str(out), str(ready)], cwd=ROOT)
    deadline = time.monotonic() + 60
    while not ready.exists():
        assert proc.poll() is None and time.monotonic() < deadline, "holder did not start"
        time.sleep(0.02)
    return proc


def test_a_second_writer_is_refused_naming_the_holder(tmp_path) -> None:
    out = tmp_path / "r"
    proc = _holder(out, tmp_path / "ready")
    try:
        with (
            pytest.raises(OutputInUse, match=rf"in use by pid {proc.pid} on .*since"),
            writer_lock(out),
        ):
            pass
        study = write_study(tmp_path / "s.toml")
        rc, _, err = run_cli(["study", str(study), "--out", str(out), "--no-timing"])
        assert rc == 2 and f"pid {proc.pid}" in err
    finally:
        proc.kill()
        proc.wait()
    with writer_lock(out):  # the dead holder's lock is taken over
        assert json.loads((out / ".lock").read_text())["pid"] == os.getpid()


# --- the same deadline everywhere, the resume key -------------------------------------------------


def study_runs(report: Path) -> pd.DataFrame:
    """runs.csv without the runs of the study's hidden zero-force reference."""
    runs = pd.read_csv(report / "data" / "runs.csv")
    return runs[runs["controller"] != REFERENCE]


def test_a_study_whose_controller_hangs_ends_within_its_deadline(tmp_path) -> None:
    study = write_study(tmp_path / "s.toml", controller=f"{FAULTY}:HangStep", seeds=2)
    t0 = time.monotonic()
    rc, _, err = run_cli(
        ["study", str(study), "--run-deadline-s", "1", "--jobs", "1", "--no-timing"]
    )
    assert time.monotonic() - t0 < 60
    assert rc == 1 and "every run of C failed" in err
    runs = study_runs(tmp_path / "s.report")
    assert (runs["status"] == "failed").all() and runs["reason"].str.contains("deadline").all()

    from workbench.study.api import run_study

    frame = run_study(study, jobs=1, run_deadline_s=1, timing_reps=None)
    assert (frame["status"] == "failed").all()


def test_resume_does_not_reuse_a_run_failed_under_another_step_budget(tmp_path) -> None:
    slow = tmp_path / "slow.py"
    slow.write_text(
        textwrap.dedent(
            """
            import time
            import numpy as np

            class Slow:
                name = "slow"
                def reset(self, ctx):
                    pass
                def step(self, obs):
                    time.sleep(0.02)
                    return np.zeros(3)
            """
        )
    )
    study = write_study(tmp_path / "s.toml", controller="slow.py:Slow", seeds=1)
    base = ["study", str(study), "--jobs", "1", "--no-timing"]
    rc, _, _ = run_cli([*base, "--step-budget-ms", "5"])
    assert rc == 1
    runs = study_runs(tmp_path / "s.report")
    assert runs["status"].tolist() == ["failed"]
    rc, out, err = run_cli([*base, "--step-budget-ms", "5000", "--resume"])
    assert rc == 0, err
    assert "(0 reused" in out
    runs = study_runs(tmp_path / "s.report")
    assert runs["status"].tolist() == ["ok"]


def test_reuse_of_failed_rows_follows_the_deadline() -> None:
    failed = {"status": "failed", "run_deadline_s": 3.0}
    assert engine.reusable(failed, 3.0) and not engine.reusable(failed, 10.0)
    assert engine.reusable({"status": "ok", "run_deadline_s": 3.0}, 10.0)
    assert not engine.reusable(None, 3.0)


# --- a big study asks first; the time left is paced after start-up ------------------------------


def test_a_study_above_the_confirmation_size_needs_yes(tmp_path) -> None:
    from workbench.study.settings import CONFIRM_RUNS

    study = write_study(tmp_path / "s.toml", seeds=1000)
    values = ", ".join(f"{0.5 + 0.01 * i:.2f}" for i in range(CONFIRM_RUNS // 1000 + 1))
    study.write_text(
        study.read_text() + f'\n[[sweep]]\nfield = "steady_start"\nvalues = [{values}]\n'
    )
    study.write_text(study.read_text().replace("duration = 1.0", "duration = 2.0"))
    rc, _, err = run_cli(["study", str(study), "--no-timing"])
    assert rc == 2, err
    line = err.strip().splitlines()[-1]
    assert f"more than {CONFIRM_RUNS} runs; give --yes" in line and "simulated hours" in line
    assert not (tmp_path / "s.report" / "data" / "runs.csv").exists()


def test_time_left_is_paced_from_the_first_result_not_the_start_up() -> None:
    from workbench.cli.run_flags import LineProgress

    now = [0.0]
    bar = LineProgress(100, io.StringIO(), clock=lambda: now[0])
    now[0] = 50.0  # start-up: workers spawned, code compiled
    bar.update(10)
    assert math.isnan(bar.remaining_s(now[0]))
    now[0] = 60.0
    bar.update(10)  # 10 runs in 10 s since the first result
    assert bar.remaining_s(now[0]) == pytest.approx(80.0)


@pytest.mark.parametrize(
    ("flags", "out"),
    [
        ([], "reports"),
        (["--seeds", "20"], "reports"),
        (["--seeds", "5"], "reports-scratch"),  # SEEDS=5 make compare
        (["--quick"], "reports-scratch"),
        (["--only", "table5"], "reports-scratch"),
        (["--controller", "tdc"], "reports-scratch"),
        (["--quick", "--out", "reports"], "reports"),  # asked for explicitly
    ],
)
def test_only_the_full_compare_writes_the_committed_report_by_default(
    flags, out, monkeypatch
) -> None:
    from workbench.cli.compare import _settings, load_config
    from workbench.cli.main import build_parser

    monkeypatch.chdir(ROOT)
    args = build_parser().parse_args(["compare", *flags])
    settings, _ = _settings(args, load_config(None))
    assert settings.out == (ROOT / out).resolve()
