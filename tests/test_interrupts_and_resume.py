"""Interrupting a compare (a kill, Ctrl-C, a dead worker, a hung step) never costs a finished
result: the previous report stays intact, no worker outlives the compare, and `--resume`
finishes with the numbers of an uninterrupted run."""

from __future__ import annotations

import contextlib
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pandas as pd
import pytest

from tests.helpers import FAULTY, ROOT
from tests.helpers import faulty_controllers as fc
from tests.helpers.cli import run_cli
from tests.helpers.processes import gate_env, pool_workers, stop_session, wait_until_gated
from workbench.cli.main import main
from workbench.sim import interrupts
from workbench.sim.runner import run
from workbench.sim.scenario import builtin_scenario
from workbench.study.results import ResultStore, atomic_write_text

# signals to whole process groups, kills of pool workers found by their parent: alone on the machine
pytestmark = pytest.mark.serial

SHORT = builtin_scenario("paper-case1").with_(duration=1.0, steady_start=0.5)
# how a run was executed, not what it computed: timings and whether its seeds ran as one batch
TIMING = ("step_us", "run_compute_s", "wall_s", "solver_time", "batched")


def deterministic(frame: pd.DataFrame) -> pd.DataFrame:
    keep = [c for c in frame.columns if not any(t in c for t in TIMING)]
    return frame[sorted(keep)].sort_values("run_id").reset_index(drop=True)


# --- interruption, Ctrl-C, resume -----------------------------------------------------------------

# per seed (--no-batch): many small runs; the gated controller holds the compare open (see
# _start), so an interruption always lands mid-compare, however loaded the machine
BIG = ["--quick", "--seeds", "12", "--only", "table5", "--no-batch"]
BIG += ["--controller", f"{FAULTY}:GatedStep"]
BIG_RUNS = 3 * 4 * 12  # table5: 3 noise cases x (3 laws + the gated one) x 12 seeds


def _start(out: Path, gate_after: int) -> subprocess.Popen:
    """The compare in its own session, held open by the gate (see processes.gate_env)."""
    cmd = [sys.executable, "-m", "workbench", "compare", *BIG, "--out", str(out), "--jobs", "2"]
    return subprocess.Popen(
        cmd,
        cwd=ROOT,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        start_new_session=True,
        env=gate_env(out, gate_after),
    )


@pytest.fixture(scope="module")
def previous(tmp_path_factory) -> Path:
    """A finished small report that later interrupted compares must leave intact."""
    out = tmp_path_factory.mktemp("prev") / "r"
    assert main(["compare", "--quick", "--seeds", "2", "--only", "fig4", "--out", str(out)]) == 0
    return out


def _snapshot(out: Path) -> dict[str, bytes]:
    files = [out / "index.html", out / "data" / "runs.csv"]
    files += sorted((out / "figures").glob("*.svg")) + sorted((out / "tables").glob("*"))
    snap = {str(p.relative_to(out)): p.read_bytes() for p in files}
    with ResultStore(out, readonly=True) as store:  # the report's part of the database
        snap["manifest"] = json.dumps(store.read_manifest(), sort_keys=True).encode()
        # what the runs computed: a later compare that simulates a run of the same id again
        # (without --resume) saves its row anew, with that simulation's timings and batching
        runs = deterministic(store.read_runs_table())
        snap["report runs"] = runs.to_csv(index=False).encode()
    return snap


def test_killed_pool_leaves_report_intact_and_resume_completes_identically(
    previous: Path, tmp_path: Path
) -> None:
    out = tmp_path / "r"
    import shutil

    shutil.copytree(previous, out)
    before = _snapshot(out)
    n_prev = ResultStore(out).count()
    proc = _start(out, gate_after=n_prev + 6)
    try:
        wait_until_gated(proc, out)
        os.killpg(proc.pid, signal.SIGKILL)  # the compare and its worker pool, at once
        proc.wait(timeout=30)
    finally:
        stop_session(proc)
    assert _snapshot(out) == before  # the previous report is untouched and readable
    assert "fig4" in (out / "index.html").read_text()
    leftovers = [p for p in (out / "data").rglob("*") if p.name.endswith(".tmp")]
    assert len(leftovers) <= 2  # at most the files being written at the kill, never read

    rc, _, _ = run_cli(["compare", *BIG, "--out", str(out), "--jobs", "2", "--resume"])
    assert rc == 0
    settings_ = ResultStore(out).read_manifest()["settings"]
    assert settings_["reused"] >= 6 and settings_["runs"] == BIG_RUNS
    fresh = tmp_path / "fresh"
    rc, _, _ = run_cli(["compare", *BIG, "--out", str(fresh), "--jobs", "1"])
    assert rc == 0
    a = deterministic(pd.read_csv(out / "data" / "runs.csv"))
    b = deterministic(pd.read_csv(fresh / "data" / "runs.csv"))
    pd.testing.assert_frame_equal(a, b)
    t_a = pd.read_csv(out / "tables" / "table5.csv")
    t_b = pd.read_csv(fresh / "tables" / "table5.csv")
    cols = ["whole_mean", "whole_lo", "whole_hi", "steady_mean", "paper", "status"]
    pd.testing.assert_frame_equal(t_a[cols], t_b[cols])


def test_killed_workers_do_not_stop_the_compare_and_their_runs_are_run_again(
    previous: Path, tmp_path: Path
) -> None:
    import shutil

    out = tmp_path / "r"
    shutil.copytree(previous, out)
    n_prev = ResultStore(out).count()
    proc = _start(out, gate_after=n_prev + 4)
    try:
        wait_until_gated(proc, out)
        workers = pool_workers(proc.pid)
        assert workers, "no worker processes found"
        # the first is alive (the compare waits at the gate, it cannot be done); once it is
        # killed the compare stops its pool, which may reap the others before this loop does
        os.kill(workers[0], signal.SIGKILL)  # e.g. the out-of-memory killer
        for pid in workers[1:]:
            with contextlib.suppress(ProcessLookupError):
                os.kill(pid, signal.SIGKILL)
        (out.parent / "gate-open").touch()  # the runs in flight may finish when run again
        _, err = proc.communicate(timeout=300)
    finally:
        stop_session(proc)
    err = err.decode()
    assert proc.returncode == 0, err
    assert "Traceback" not in err
    runs = pd.read_csv(out / "data" / "runs.csv")
    assert len(runs) == BIG_RUNS and (runs["status"] == "ok").all(), runs["reason"].unique()


def test_ctrl_c_stops_the_pool_cleanly(previous: Path, tmp_path: Path) -> None:
    import shutil

    out = tmp_path / "r"
    shutil.copytree(previous, out)
    before = _snapshot(out)
    n_prev = ResultStore(out).count()
    proc = _start(out, gate_after=n_prev + 2)
    try:
        wait_until_gated(proc, out)
        os.killpg(proc.pid, signal.SIGINT)  # what a terminal sends on Ctrl-C: every process
        _, err = proc.communicate(timeout=60)
    except BaseException:
        stop_session(proc)
        raise
    err = err.decode()
    assert proc.returncode == 130, err
    assert "interrupted" in err and "Traceback" not in err
    deadline = time.monotonic() + 10
    while time.monotonic() < deadline:  # no worker outlives the compare
        try:
            os.killpg(proc.pid, 0)
        except ProcessLookupError:
            break
        time.sleep(0.1)
    else:
        raise AssertionError("worker processes still alive after Ctrl-C")
    assert _snapshot(out) == before


def test_resume_reuses_finished_runs(previous: Path) -> None:
    rc, _, _ = run_cli(
        ["compare", "--quick", "--seeds", "2", "--only", "fig4", "--out", str(previous)]
        + ["--resume"]
    )
    assert rc == 0
    s = ResultStore(previous).read_manifest()["settings"]
    assert s["reused"] == s["runs"] == 6


# --- atomic writes ---------------------------------------------------------------------------


def test_atomic_write_keeps_the_old_file_when_interrupted(tmp_path, monkeypatch) -> None:
    path = tmp_path / "index.html"
    atomic_write_text(path, "old")

    def boom(*_args):
        raise KeyboardInterrupt

    monkeypatch.setattr(os, "replace", boom)
    with pytest.raises(KeyboardInterrupt):
        atomic_write_text(path, "new")
    assert path.read_text() == "old"
    assert list(tmp_path.iterdir()) == [path]


def test_a_real_ctrl_c_still_interrupts_a_run(short_toml: Path, tmp_path: Path) -> None:
    cmd = [sys.executable, "-m", "workbench", "run", "--scenario", str(short_toml)]
    marker = tmp_path / "hanging"
    proc = subprocess.Popen(
        [*cmd, "--controller", f"{FAULTY}:HangStep"],
        cwd=ROOT,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        env={**os.environ, "HANG_MARKER": str(marker)},
    )
    deadline = time.monotonic() + 120  # importing and reaching the hanging step, however slow
    while not marker.exists() and proc.poll() is None and time.monotonic() < deadline:
        time.sleep(0.05)
    assert marker.exists() and proc.poll() is None
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=30)
    assert proc.returncode == 130 and "interrupted" in err.decode()


def test_only_a_signal_is_the_users_interrupt() -> None:
    restore = interrupts.install()
    try:
        trace = run(SHORT, fc.InterruptInStep())
        assert trace.status == "failed" and "KeyboardInterrupt" in trace.reason
        with pytest.raises(KeyboardInterrupt):
            interrupts.on_sigint(signal.SIGINT, None)  # what a real Ctrl-C runs
        assert interrupts.is_user_interrupt()
    finally:
        restore()


# --- processes ------------------------------------------------------------------------------------


@pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="needs /proc")
def test_workers_exit_when_the_compare_is_killed(tmp_path: Path) -> None:
    out = tmp_path / "r"
    cmd = [sys.executable, "-m", "workbench", "compare", "--quick", "--seeds", "12", "--no-batch"]
    cmd += ["--only", "table5", "--controller", f"{FAULTY}:GatedStep"]
    cmd += ["--out", str(out), "--jobs", "2"]
    proc = subprocess.Popen(
        cmd, cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
        start_new_session=True, env=gate_env(out, 2),
    )  # fmt: skip
    try:
        wait_until_gated(proc, out)  # held open: its workers are certainly alive
        workers = pool_workers(proc.pid)
        assert workers, "no worker processes"
        os.kill(proc.pid, signal.SIGKILL)  # only the compare: its workers must follow
        proc.wait(timeout=30)
    except BaseException:
        stop_session(proc)
        raise
    deadline = time.monotonic() + 10
    alive = workers
    while alive and time.monotonic() < deadline:
        time.sleep(0.1)
        alive = [p for p in workers if Path(f"/proc/{p}").exists() and not _zombie(p)]
    assert not alive, f"workers {alive} outlived the compare"


def _zombie(pid: int) -> bool:
    try:
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0] == "Z"
    except OSError:
        return True


def test_stale_temporary_files_are_removed_on_the_next_run(tmp_path: Path) -> None:
    out = tmp_path / "r"
    runs = out / "data" / "runs"
    runs.mkdir(parents=True)
    dead = runs / ".abc.json.999999999.x1y2.tmp"  # no process has this pid
    live = runs / f".abc.json.{os.getppid()}.x1y2.tmp"  # a live writer: keep
    old_untagged = out / "data" / ".runs.csv.zz.tmp"
    for p in (dead, live, old_untagged):
        p.write_text("partial")
    os.utime(old_untagged, (time.time() - 7200, time.time() - 7200))
    assert ResultStore(out).remove_stale_temporaries() == 2
    assert not dead.exists() and not old_untagged.exists() and live.exists()
    dead.write_text("partial")
    rc, _, err = run_cli(
        ["compare", "--quick", "--seeds", "1", "--only", "fig4"]
        + ["--out", str(out), "--jobs", "1"]
    )
    assert rc == 0, err
    assert not dead.exists() and live.exists()
