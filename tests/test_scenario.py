"""Scenario validation: every bad value is rejected with a message naming its field."""

from __future__ import annotations

import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from workbench.sim.scenario import (
    Scenario,
    ScenarioError,
    builtin_scenario,
    builtin_scenarios,
    load_scenario,
    scenario_from_dict,
)
from workbench.sim.scenario_checks import MAX_INTEGRATION_STEPS

# field -> a strategy of values that must be rejected
BAD_TOP = {
    "T": st.one_of(st.floats(max_value=0.0), st.just(0.015), st.just(math.inf), st.text()),
    "dt": st.one_of(st.floats(max_value=0.0), st.floats(min_value=1.5, max_value=1e6)),
    "duration": st.one_of(st.floats(max_value=0.0), st.just(10.005), st.floats(min_value=2e5)),
    "steady_start": st.one_of(
        st.floats(max_value=-1e-3), st.floats(min_value=101.0, max_value=1e9)
    ),
    "seed": st.one_of(st.integers(max_value=-1), st.floats(), st.text(), st.booleans()),
    "kp": st.one_of(
        st.lists(st.floats(max_value=-1e-3), min_size=3, max_size=3),
        st.lists(st.floats(0, 10), min_size=0, max_size=2),
    ),
    "kd": st.lists(st.just(math.nan), min_size=3, max_size=3),
    "psi_c": st.one_of(st.floats(min_value=1.58, max_value=1e3), st.floats(max_value=-1.58)),
    "tau_max": st.one_of(
        st.floats(max_value=0.0),
        st.text(min_size=1).filter(lambda s: s.isalpha() and s.lower() not in ("inf", "none")),
    ),
    "drag_scale": st.one_of(st.floats(max_value=-1e-6), st.floats(min_value=101.0, max_value=1e9)),
    "added_mass_scale": st.floats(max_value=-1e-6),
    "process_noise": st.text().filter(lambda s: s not in ("none", "velocity", "force")),
    "divergence_bound": st.floats(max_value=0.0),
}


@settings(max_examples=25, deadline=None)
@given(data=st.data())
@pytest.mark.parametrize("field", sorted(BAD_TOP))
def test_bad_top_level_values_name_the_field(field, data):
    value = data.draw(BAD_TOP[field])
    with pytest.raises(ScenarioError) as err:
        scenario_from_dict({field: value})
    assert field in str(err.value)


@settings(max_examples=40, deadline=None)
@given(
    key=st.sampled_from(["q", "r"]),
    values=st.one_of(
        st.lists(st.floats(max_value=-1e-9), min_size=3, max_size=3),
        st.lists(st.just(math.inf), min_size=3, max_size=3),
        st.lists(st.floats(0, 1), min_size=4, max_size=6),
        st.lists(st.text(), min_size=3, max_size=3),
    ),
)
def test_bad_noise_names_the_field(key, values):
    with pytest.raises(ScenarioError, match=f"noise.{key}"):
        scenario_from_dict({"noise": {key: values}})


@settings(max_examples=30, deadline=None)
@given(key=st.text(min_size=1).filter(lambda k: k not in Scenario.__dataclass_fields__))
def test_unknown_keys_are_rejected(key):
    if key in ("base", "vehicle", "noise", "reference"):
        return
    with pytest.raises(ScenarioError, match="unknown key"):
        scenario_from_dict({key: 1})


@pytest.mark.parametrize(
    ("data", "field"),
    [
        ({"vehicle": {"m_u": -3.0}}, "vehicle.m_u"),
        ({"vehicle": {"mass": 3.0}}, "vehicle.mass"),
        ({"noise": {"case": 4}}, "noise.case"),
        ({"noise": {"mode": "sometimes"}}, "noise.mode"),
        ({"reference": {"kind": "spiral"}}, "reference.kind"),
        ({"reference": {"kind": "helix", "period": -1.0}}, "reference.period"),
        ({"reference": {"kind": "step", "radius": 1.0}}, "reference.radius"),
        ({"base": "paper-case9"}, "scenario"),
    ],
)
def test_nested_errors_name_the_field(data, field):
    with pytest.raises(ScenarioError, match=field.replace(".", r"\.")):
        scenario_from_dict(data)


def test_toml_file_round_trip(tmp_path):
    path = tmp_path / "mine.toml"
    path.write_text(
        'base = "paper-case2"\nT = 0.05\nduration = 30.0\nseed = 7\n'
        '[noise]\nmode = "velocity"\n[reference]\nkind = "helix"\nradius = 2.0\n'
    )
    s = load_scenario(path)
    assert (s.T, s.duration, s.seed, s.noise_case, s.process_noise) == (
        0.05,
        30.0,
        7,
        2,
        "velocity",
    )
    assert s.reference.kind == "helix" and s.reference.radius == 2.0
    assert s.substeps == 5 and s.n_steps == 600


def test_bad_toml_and_missing_file(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text("T = = 3")
    with pytest.raises(ScenarioError, match="not valid TOML"):
        load_scenario(bad)
    with pytest.raises(ScenarioError, match="not found"):
        load_scenario(tmp_path / "nope.toml")


def test_builtins_match_the_paper():
    table = builtin_scenarios()
    for case in (1, 2, 3):
        s = table[f"paper-case{case}"]
        assert (s.T, s.duration, s.noise_case) == (0.01, 100.0, case)
        assert table[f"paper-case{case}-mpc"].duration == 80.0
    s = builtin_scenario("paper-case1")
    assert s.noise.q == (0.16, 0.04, 0.09) and s.noise.r == (0.64, 0.04, 1.0)
    assert s.kp == (19.0, 8.0, 3.0) and s.kd == (37.0, 15.0, 4.0)


def test_digest_ignores_seed_but_not_physics():
    s = builtin_scenario("paper-case1")
    assert s.digest() == s.with_(seed=9).digest()
    assert s.digest() != s.with_(drag_scale=2.0).digest()


# --- checked after scaling, against the run's extent ----------------------------------------


def _scenario_error(data: dict) -> str:
    with pytest.raises(ScenarioError) as info:
        scenario_from_dict({"base": "paper-case1", **data})
    return str(info.value)


def test_derived_plant_is_validated_after_scaling_naming_what_the_user_set() -> None:
    # a total mass below the rigid-body mass (negative added mass) is refused before scaling
    msg = _scenario_error({"vehicle": {"m_u": 100.0}, "added_mass_scale": 3.0})
    assert "vehicle.m_u=100.0" in msg and "rigid-body mass vehicle.m=219.8" in msg
    msg = _scenario_error({"vehicle": {"k_uu": 1e307}, "drag_scale": 100.0})
    assert "drag_scale=100.0" in msg and "vehicle.k_uu" in msg
    assert "noise.q" in _scenario_error({"noise": {"q": [1e300, 0.0, 0.0]}})


@pytest.mark.parametrize(
    "reference, quantity",
    [
        ({"kind": "helix", "period": 1e-6}, "velocity"),
        ({"kind": "paper", "z_depth": 1e9}, "position"),
        ({"kind": "sine", "period": [1e-300, 40.0, 40.0]}, "velocity"),
        ({"kind": "waypoints", "points": [[0, 0, 0], [5, 0, 0]], "times": [0, 0.01]}, "velocity"),
    ],
)
def test_absurd_references_are_rejected_at_load(reference: dict, quantity: str) -> None:
    msg = _scenario_error({"reference": reference})
    assert "reference" in msg and quantity in msg and "allowed at most" in msg


@pytest.mark.parametrize(
    "reference, field",
    [
        ({"kind": "sine", "period": 0.0}, "period"),
        ({"kind": "helix", "center": 5.0}, "center"),
        ({"kind": "helix", "radius": [1, 2]}, "radius"),
        ({"kind": "step", "target": [1, 2]}, "target"),
        ({"kind": "waypoints", "points": [1, 2], "times": [0, 1]}, "points"),
    ],
)
def test_reference_fields_of_the_wrong_shape_name_the_field(reference: dict, field: str) -> None:
    assert f"reference.{field}=" in _scenario_error({"reference": reference})


def test_integration_steps_per_run_are_limited() -> None:
    msg = _scenario_error({"dt": 1e-9})
    assert "dt=1e-09" in msg and f"{MAX_INTEGRATION_STEPS:,}" in msg
    scenario_from_dict({"base": "paper-case1", "dt": 0.001})  # 10^5 steps: fine


def test_same_physics_has_the_same_digest() -> None:
    a = Scenario(duration=100, kp=(19, 8, 3), psi_c=-0.0, current=(0, 0, 0))
    b = Scenario(duration=100.0, kp=(19.0, 8.0, 3.0), psi_c=0.0, current=(0.0, 0.0, 0.0))
    assert a.digest() == b.digest()
    assert a.digest() != b.with_(duration=50.0).digest()
