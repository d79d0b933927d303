"""The solver's own time: a number for every QP backend that times its solves, "not reported"
with the reason for a controller that solved QPs without a time, "-" for a law that solves
none, in a study's compute-time table as in the compare's Table 8."""

from __future__ import annotations

import math
from pathlib import Path

import pandas as pd

from workbench.cli.main import main
from workbench.report.timing import SOLVER_NOT_REPORTED, solver_time_text

STUDY = """
title = "solver time"
seeds = 1
metrics = ["rms_steady", "step_time"]
[[scenario]]
label = "case 1"
base = "paper-case1"
duration = 1.0
steady_start = 0.5
[[controller]]
label = "TDC"
name = "tdc"
[[controller]]
label = "MPC numpy"
name = "mpc"
options = { backend = "numpy", solver = "unconstrained" }
[[controller]]
label = "untimed"
name = "untimed.py:UntimedSolves"
"""
# a law that counts QP solves in info() but times none of them (as a backend without a clock)
UNTIMED = """
import numpy as np


class UntimedSolves:
    name = "untimed_solves"

    def reset(self, ctx):
        self.solves = 0

    def step(self, obs):
        self.solves += 1
        return np.zeros(3)

    def info(self):
        return {"solves": float(self.solves), "solver_failures": 0.0}
"""


def test_the_text_says_why_a_time_is_missing() -> None:
    assert solver_time_text(12.345, 5.0) == "12.35"
    assert solver_time_text(math.nan, 5.0) == SOLVER_NOT_REPORTED
    assert "backend" in SOLVER_NOT_REPORTED
    assert solver_time_text(math.nan, 0.0) == solver_time_text(math.nan, math.nan) == "-"


def test_a_studys_compute_time_table_shows_each_backends_solver_time(tmp_path: Path) -> None:
    path = tmp_path / "solver.toml"
    path.write_text(STUDY)
    (tmp_path / "untimed.py").write_text(UNTIMED)
    out = tmp_path / "out"
    assert main(["study", str(path), "--out", str(out), "--jobs", "1", "--timing-reps", "1"]) == 0
    lines = [line for line in (out / "tables" / "study_timing.md").read_text().splitlines()]
    table = [[c.strip() for c in line.split("|")] for line in lines if line.startswith("| ")]
    head, rows = table[0], table[1:]
    by_label = {row[head.index("controller")]: row for row in rows}

    def cell(label: str) -> str:
        return by_label[label][head.index("solver's own time (us)")]

    assert cell("TDC") == "-"
    assert cell("untimed") == SOLVER_NOT_REPORTED
    assert float(cell("MPC numpy")) > 0  # every built-in backend times its solves
    assert "solver_us" in pd.read_csv(out / "tables" / "study_timing.csv").columns
