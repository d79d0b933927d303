"""A search killed with SIGKILL mid-trial and resumed gives the same trials and best point as
one that ran through (the optuna study in OUT/data/search.sqlite, the runs in the results
database)."""

from __future__ import annotations

import json
import os
import signal
import sqlite3
import subprocess
import sys
import time
from pathlib import Path

import pytest

from tests.helpers.search_cases import HELPERS, tune_study
from workbench.study.search.api import run_search

ROOT = Path(__file__).resolve().parents[1]
TRIALS = 12


def _study() -> dict:
    study = tune_study(TRIALS)
    study["controller"][0]["name"] = f"{HELPERS}:SlowShiftedPD"
    return study


def _toml(study: dict, path: Path) -> None:
    """The study dict as a TOML file (JSON values are TOML values here)."""
    s = study["search"]
    lines = [f"title = {json.dumps(study['title'])}", f"seeds = {study['seeds']}", "[[scenario]]"]
    for k, v in study["scenario"][0].items():
        if not isinstance(v, dict):
            lines.append(f"{k} = {json.dumps(v)}")
    for table in ("reference", "noise"):
        lines.append(f"[scenario.{table}]")
        lines += [f"{k} = {json.dumps(v)}" for k, v in study["scenario"][0][table].items()]
    c = study["controller"][0]
    lines += [
        "[[controller]]",
        f"label = {json.dumps(c['label'])}",
        f"name = {json.dumps(c['name'])}",
    ]
    lines += ["[search]", f"use = {json.dumps(s['use'])}", f"trials = {s['trials']}"]
    lines += [f"heldout_seeds = {json.dumps(s['heldout_seeds'])}"]
    lines += ['objective = { metric = "rms_steady", axes = "x" }', "[search.space.shifted]"]
    lines += ["a = { low = 0.0, high = 1.0 }", "b = { low = 0.0, high = 1.0 }"]
    path.write_text("\n".join(lines) + "\n")


def _states(out: Path) -> dict[str, int]:
    """Trials per state in the search's trial store."""
    db = out / "data" / "search.sqlite"
    if not db.is_file():
        return {}
    try:
        with sqlite3.connect(db, timeout=5) as con:
            return dict(con.execute("SELECT state, count(*) FROM trials GROUP BY state"))
    except sqlite3.Error:
        return {}


def _history(run) -> list[tuple]:
    return [(h["trial"], h["point"], h["value"]) for h in run.study.meta["studies"][0]["history"]]


@pytest.mark.serial
def test_sigkill_mid_trial_then_resume_gives_the_same_trials_and_best(tmp_path):
    study = _study()
    file = tmp_path / "killed.toml"
    _toml(study, file)
    out = tmp_path / "killed.report"
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    proc = subprocess.Popen(
        [sys.executable, "-m", "workbench", "study", str(file), "--out", str(out), "--jobs", "1"],
        env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True,
    )  # fmt: skip
    try:
        deadline = time.monotonic() + 120
        while _states(out).get("COMPLETE", 0) < 4 and proc.poll() is None:
            assert time.monotonic() < deadline, "the search did not get going"
            time.sleep(0.05)
        while _states(out).get("RUNNING", 0) == 0 and proc.poll() is None:
            time.sleep(0.01)  # a round asked (stored with its points), its runs going
        os.killpg(proc.pid, signal.SIGKILL)
    finally:
        proc.wait(timeout=30)
    killed = _states(out)
    assert killed.get("RUNNING", 0) > 0 and killed.get("COMPLETE", 0) < TRIALS, killed
    resumed = run_search(file, out=out, resume=True)
    through = run_search(tune_study(TRIALS), out=tmp_path / "through")  # the same law, no wait
    assert _history(resumed) == _history(through)
    assert (
        resumed.study.meta["controllers"][0]["best"] == through.study.meta["controllers"][0]["best"]
    )
    assert resumed.study.meta["reused"] > 0  # the killed run's finished runs were not run again
