"""A small study file and a writer, shared by the study tests."""

from __future__ import annotations

from pathlib import Path


def write(tmp_path: Path, text: str, name: str = "study.toml") -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


SMALL = """
title = "small"
seeds = 3
baseline = "TDC"
[[scenario]]
label = "case 1"
base = "paper-case1"
duration = 4.0
steady_start = 2.0
[[controller]]
label = "TDC"
name = "tdc"
[[controller]]
label = "EnKF"
name = "enkf_tde"
estimator_options = { n_ensemble = 20 }
"""
