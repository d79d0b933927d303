"""A study file: its expansion into cells, its sweeps, and a bad file (exit 2, one line naming
the key, nothing written)."""

from __future__ import annotations

import pandas as pd
import pytest

from tests.helpers.study_files import SMALL, write
from workbench.cli.main import main
from workbench.study.studyfile import StudyError, load_study_file, points, to_study


def test_two_sweeps_expand_to_the_cartesian_product(tmp_path):
    text = (
        SMALL
        + """
[[scenario]]
label = "case 2"
name = "paper-case2"
[[sweep]]
field = "T"
values = [0.01, 0.02]
[[sweep]]
field = "controller.EnKF.estimator_options.n_ensemble"
values = [10, 20, 40]
"""
    )
    study = load_study_file(write(tmp_path, text))
    assert points(study) == [
        {"T": t, "controller.EnKF.estimator_options.n_ensemble": n}
        for t in (0.01, 0.02)
        for n in (10, 20, 40)
    ]
    cells = to_study(study).experiments[0].cells
    assert len(cells) == 2 * 3 * 2 * 2  # T x n_ensemble x scenarios x controllers
    labels = {tuple(c.labels.values()) for c in cells}
    assert len(labels) == len(cells)
    assert ("case 2", 0.02, 40, "EnKF") in labels
    cell = next(c for c in cells if tuple(c.labels.values()) == ("case 2", 0.02, 40, "EnKF"))
    assert cell.scenario.T == 0.02 and cell.scenario.noise_case == 2
    assert cell.spec.options == {"estimator_options": {"n_ensemble": 40}}
    tdc = [c for c in cells if c.labels["controller"] == "TDC" and c.labels["T"] == 0.01]
    assert len({(c.scenario.digest(), c.spec.key()) for c in tdc}) == 2  # one run per scenario
    # the hidden zero-force reference: its own experiment, one cell per sweep point and
    # scenario, one run per distinct scenario (the n_ensemble sweep leaves it unchanged)
    built = to_study(study)
    refs = built.experiments[1].cells
    assert [r["cell"] for r in built.meta["references"]] == list(range(2 * 3 * 2))
    assert len(refs) == 2 * 3 * 2 and {c.spec.name for c in refs} == {"zero_force"}
    assert len({(c.scenario.digest(), c.spec.key()) for c in refs}) == 2 * 2


def test_sub_table_sweeps_keep_the_other_fields(tmp_path):
    text = """
title = "helix radius"
seeds = [3, 5]
[[scenario]]
label = "helix"
base = "paper-case2"
[scenario.reference]
kind = "helix"
period = 40.0
[[controller]]
label = "TDC"
name = "tdc"
[[sweep]]
field = "reference.radius"
values = [1.0, 4.0]
[[sweep]]
field = "noise.r"
values = [[0.1, 0.2, 0.3]]
"""
    study = load_study_file(write(tmp_path, text))
    cells = to_study(study).experiments[0].cells
    assert [c.scenario.reference.radius for c in cells] == [1.0, 4.0]
    assert all(c.scenario.reference.period == 40.0 for c in cells)
    assert all(c.scenario.noise.r == (0.1, 0.2, 0.3) for c in cells)
    assert all(c.scenario.noise.q == cells[0].scenario.noise.q for c in cells)
    assert cells[0].seeds == (3, 5)


def test_sweeps_of_one_sub_table_combine(tmp_path):
    text = (
        SMALL
        + """
[[sweep]]
field = "noise.q"
values = [[0.0, 0.0, 0.0]]
[[sweep]]
field = "noise.r"
values = [[0.1, 0.2, 0.3], [1.0, 1.0, 1.0]]
"""
    )
    cells = to_study(load_study_file(write(tmp_path, text))).experiments[0].cells
    assert {c.scenario.noise.q for c in cells} == {(0.0, 0.0, 0.0)}
    assert [c.scenario.noise.r for c in cells[::2]] == [(0.1, 0.2, 0.3), (1.0, 1.0, 1.0)]


def test_a_combination_of_valid_sweep_values_can_still_be_invalid(tmp_path, capsys):
    text = (
        SMALL
        + """
[[sweep]]
field = "T"
values = [0.01, 0.02]
[[sweep]]
field = "duration"
values = [4.0, 4.01]
"""
    )
    out = tmp_path / "out"
    assert main(["study", str(write(tmp_path, text)), "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert "sweep point" in err and "duration=4.01" in err and len(err.splitlines()) == 1
    assert not out.exists()


def test_quick_keeps_at_least_two_steps_of_a_long_sampling_time(tmp_path):
    """--quick of a 5-s run at T = 1 s would be 0.5 s, shorter than one step."""
    text = SMALL.replace(
        "duration = 4.0\nsteady_start = 2.0", "T = 1.0\nduration = 5.0\nsteady_start = 2.0"
    )
    path = write(tmp_path, text.replace("seeds = 3", "seeds = 1"))
    out = tmp_path / "out"
    assert main(["study", str(path), "--quick", "--no-timing", "--out", str(out)]) == 0
    runs = pd.read_csv(out / "data" / "runs.csv")
    assert (runs["status"] == "ok").all() and (runs["n_steps"] == 2).all()


# --- bad files: exit 2, one line naming the key, nothing written ----------------------------------

BAD = {
    "unknown key": ('colour = "red"\n' + SMALL, "colour: unknown key"),
    "unknown controller key": (SMALL + 'colour = "red"\n', "[[controller]] 2 colour: unknown key"),
    "unknown sweep field": (
        SMALL + '[[sweep]]\nfield = "wobble"\nvalues = [1]\n',
        "[[sweep]] 1 field = 'wobble': unknown sweep field",
    ),
    "sweep value out of range": (
        SMALL + '[[sweep]]\nfield = "T"\nvalues = [0.01, -0.5]\n',
        "[[sweep]] 1 field = 'T' value -0.5",
    ),
    "sweep option out of range": (
        SMALL
        + '[[sweep]]\nfield = "controller.EnKF.estimator_options.n_ensemble"\nvalues = [20, 1]\n',
        "[[sweep]] 1 field = 'controller.EnKF.estimator_options.n_ensemble' value 1",
    ),
    "unknown controller": (
        SMALL.replace('name = "enkf_tde"', 'name = "enkf_tdee"'),
        "[[controller]] 2 name = 'enkf_tdee': unknown controller",
    ),
    "unknown option": (
        SMALL.replace("estimator_options = {", "options = { gain = 2 }\nestimator_options = {"),
        "[[controller]] 2 ('EnKF') options",
    ),
    "option of the wrong type": (
        SMALL.replace("n_ensemble = 20 }", 'n_ensemble = "20" }'),
        "[[controller]] 2 ('EnKF') options",
    ),
    "empty scenario list": (
        'title = "t"\nscenario = []\n[[controller]]\nlabel = "a"\nname = "tdc"\n',
        "[[scenario]]: at least one entry",
    ),
    "no controller": (
        'title = "t"\n[[scenario]]\nlabel = "a"\nname = "paper-case1"\n',
        "[[controller]]: at least one entry",
    ),
    "baseline not a label": (SMALL.replace('baseline = "TDC"', 'baseline = "tdc"'), "baseline"),
    "duplicated label": (SMALL.replace('label = "EnKF"', 'label = "TDC"'), "duplicated label"),
    "bad scenario field": (SMALL.replace("duration = 4.0", "duration = -4.0"), "duration"),
    "MPC ts not a multiple of a swept T": (
        SMALL
        + '[[controller]]\nlabel = "MPC"\nname = "mpc"\noptions = { ts = 0.05 }\n'
        + '[[sweep]]\nfield = "T"\nvalues = [0.01, 0.02]\n',
        "[[controller]] 'MPC' on [[scenario]] 'case 1' (T = 0.02 s): controller mpc: "
        "option ts=0.05",
    ),
    "missing title": (SMALL.replace('title = "small"', ""), "title: missing"),
    "controller sweep without an option": (
        SMALL + '[[sweep]]\nfield = "controller.TDC"\nvalues = [1, 2]\n',
        "[[sweep]] 1 field = 'controller.TDC': expected controller.LABEL.OPTION",
    ),
    "missing controller file": (
        SMALL + '[[controller]]\nlabel = "mine"\nname = "nowhere.py:Mine"\n',
        "[[controller]] 3 name = 'nowhere.py:Mine': file not found",
    ),
}


@pytest.mark.parametrize("case", sorted(BAD))
def test_bad_study_file(case, tmp_path, capsys):
    text, needle = BAD[case]
    path = write(tmp_path, text)
    out = tmp_path / "out"
    assert main(["study", str(path), "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1, err
    assert err.startswith("error: study.toml: "), err
    assert needle in err, err
    assert "Traceback" not in err
    assert not out.exists()
    with pytest.raises(StudyError):
        load_study_file(path)
