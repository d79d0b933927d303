"""A sweep or scenario field means what it says: no silent no-op sweep, no label-only case,
no value listed twice under two spellings."""

from __future__ import annotations

import textwrap
from pathlib import Path

import pytest

from workbench.errors import ScenarioError, UserError
from workbench.sim.scenario import builtin_scenario, scenario_from_dict
from workbench.study.studyfile import load_study_file, to_study

STUDY = """
title = "t"
seeds = 2
[[scenario]]
label = "s"
base = "paper-case1"
duration = 1.0
steady_start = 0.5
[[controller]]
label = "C"
name = "tdc"
"""


def study_with(tmp_path: Path, sweep: str) -> Path:
    path = tmp_path / "s.toml"
    path.write_text(STUDY + textwrap.dedent(sweep))
    return path


def test_a_seed_sweep_is_refused_naming_the_seeds_key(tmp_path) -> None:
    path = study_with(tmp_path, '[[sweep]]\nfield = "seed"\nvalues = [1, 2]\n')
    with pytest.raises(UserError, match="seeds.*key"):
        load_study_file(path)


@pytest.mark.parametrize("values", ["[1, 1.0]", "[[0.1, 0, 0], [0.1, 0.0, 0.0]]"])
def test_one_value_in_two_spellings_is_listed_twice(tmp_path, values: str) -> None:
    field = "noise_case" if values.startswith("[1") else "current"
    path = study_with(tmp_path, f'[[sweep]]\nfield = "{field}"\nvalues = {values}\n')
    with pytest.raises(UserError, match="listed twice"):
        load_study_file(path)


def test_noise_case_sets_the_cases_noise_not_only_its_label(tmp_path) -> None:
    case3 = builtin_scenario("paper-case3")
    sc = scenario_from_dict({"base": "paper-case1", "noise_case": 3})
    assert sc.noise_case == 3 and sc.noise == case3.noise
    path = study_with(tmp_path, '[[sweep]]\nfield = "noise_case"\nvalues = [1, 3]\n')
    cells = to_study(load_study_file(path)).experiments[0].cells
    assert [c.scenario.noise for c in cells] == [builtin_scenario("paper-case1").noise, case3.noise]
    with pytest.raises(ScenarioError, match="not both"):
        scenario_from_dict({"base": "paper-case1", "noise_case": 2, "noise": {"case": 3}})


@pytest.mark.parametrize(
    ("field", "values"),
    [
        ("noise_case", "[1, 2]"),
        ("noise.mode", '["velocity", "force"]'),
        ("noise.r", "[[0.5, 0.5, 0.5], [1, 1, 1]]"),
    ],
)
def test_a_noise_sweep_over_a_scenario_given_by_noise_case_starts_from_that_case(
    tmp_path, field: str, values: str
) -> None:
    """The scenario's `noise_case = 3` and a sweep of the noise were refused as 'noise_case and
    a [noise] table' (the user gave no table); the sweep now changes that case's noise."""
    path = tmp_path / "s.toml"
    path.write_text(
        STUDY.replace("steady_start = 0.5", "steady_start = 0.5\nnoise_case = 3")
        + f'[[sweep]]\nfield = "{field}"\nvalues = {values}\n'
    )
    cells = to_study(load_study_file(path)).experiments[0].cells
    case3 = builtin_scenario("paper-case3").noise
    noises = [c.scenario.noise for c in cells]
    if field == "noise_case":
        assert noises == [builtin_scenario(f"paper-case{n}").noise for n in (1, 2)]
    elif field == "noise.mode":
        assert noises == [case3, case3]
        assert [c.scenario.process_noise for c in cells] == ["velocity", "force"]
    else:
        assert [n.q for n in noises] == [case3.q, case3.q] and noises[0].r != noises[1].r


def test_runs_name_the_study_scenario_by_its_label(tmp_path) -> None:
    import pandas as pd

    from workbench.cli.main import main

    path = study_with(tmp_path, "")
    assert main(["study", str(path), "--jobs", "1", "--no-timing"]) == 0
    runs = pd.read_csv(tmp_path / "s.report" / "data" / "runs.csv")
    assert set(runs["scenario"]) == {"s"}
