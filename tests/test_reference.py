"""References: analytic velocity and acceleration agree with finite differences of position."""

from __future__ import annotations

import numpy as np
import pytest

from workbench.api import load_scenario
from workbench.errors import ScenarioError
from workbench.sim.reference import (
    HelixReference,
    PaperReference,
    RampReference,
    SineReference,
    StepReference,
    WaypointReference,
)

REFERENCES = [
    PaperReference(),
    StepReference(target=(1.0, -2.0, 3.0)),
    RampReference(start=(1.0, 0.0, -1.0), velocity=(0.1, 0.2, -0.3)),
    SineReference(period=(10.0, 0.0, 25.0)),
    HelixReference(radius=2.0, period=30.0, climb=0.1),
    WaypointReference(),
]


@pytest.mark.parametrize("ref", REFERENCES, ids=lambda r: r.kind)
def test_derivatives_match_finite_differences(ref):
    t = np.linspace(0.3, 80.0, 997)
    h = 1e-4
    pos, vel, acc = ref.sample(t)
    p_plus, v_plus, _ = ref.sample(t + h)
    p_minus, v_minus, _ = ref.sample(t - h)
    np.testing.assert_allclose(vel, (p_plus - p_minus) / (2 * h), atol=1e-6)
    np.testing.assert_allclose(acc, (v_plus - v_minus) / (2 * h), atol=1e-5)
    assert pos.shape == vel.shape == acc.shape == (len(t), 3)


def test_paper_reference_is_eq_48():
    pos, vel, acc = PaperReference().sample(np.array([0.0, 10.0]))
    np.testing.assert_allclose(pos[0], [0.0, 1.0, 5.0])
    np.testing.assert_allclose(pos[1], [2.0, 5.0, 5.0])
    np.testing.assert_allclose(vel[0], [2 * np.pi / 20, 0.4, 0.0])


def test_waypoints_arrive_at_their_times_at_rest():
    ref = WaypointReference()
    pos, vel, _ = ref.sample(np.array(ref.times))
    np.testing.assert_allclose(pos, np.array(ref.points), atol=1e-12)
    np.testing.assert_allclose(vel, 0.0, atol=1e-12)


def test_a_too_fast_reference_names_the_duration_as_given() -> None:
    ramp = {"kind": "ramp", "velocity": [200.0, 0.0, 0.0]}
    with pytest.raises(ScenarioError) as info:
        load_scenario("paper-case1", duration=1.0, steady_start=0.5, reference=ramp)
    assert "within duration=1 s (and the 0.02 s previewed past it)" in str(info.value)
