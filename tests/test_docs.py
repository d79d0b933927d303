"""docs/reference.md is generated from the code and committed: it must be up to date."""

from __future__ import annotations

from pathlib import Path

from workbench.sim.docs import reference_markdown
from workbench.sim.scenario import Scenario

ROOT = Path(__file__).resolve().parent.parent


def test_reference_md_is_up_to_date() -> None:
    committed = (ROOT / "docs" / "reference.md").read_text()
    assert committed == reference_markdown(), "run `python -m workbench docs` and commit"


def test_ranges_in_the_docs_are_the_ones_validation_uses() -> None:
    text = reference_markdown()
    assert "| `T` | float | `0.01` | (0, 10] | s |" in text
    assert "| `steady_start` | float | `20.0` | [0, duration - T] | s |" in text
    for kind in ("paper", "step", "ramp", "sine", "helix", "waypoints"):
        assert f"### `{kind}`" in text
    assert "| `m_u` | `391.5` | (0, inf) | kg |" in text
    assert "| `radius` | float | `3.0` | [0, inf) | m |" in text
    assert "| `n_ensemble` | int | `100` |" in text  # EnKF estimator options
    # the declared range is what validation enforces, at both ends
    import pytest

    from workbench.errors import ScenarioError

    with pytest.raises(ScenarioError, match=r"psi_c=1.5707963267948966: allowed range \(-1.5708"):
        Scenario(psi_c=1.5707963267948966)
    assert Scenario(T=10.0, duration=10.0, steady_start=0.0).T == 10.0


def test_vehicle_and_reference_validation_use_the_declared_ranges() -> None:
    import pytest

    from workbench.sim.model import VehicleParams
    from workbench.sim.reference import HelixReference

    with pytest.raises(ValueError, match=r"vehicle.m_u=0.0: allowed range \(0, inf\) kg"):
        VehicleParams(m_u=0.0).validate()
    with pytest.raises(ValueError, match=r"vehicle.k_ww=-1.0: allowed range \[0, inf\)"):
        VehicleParams(k_ww=-1.0).validate()
    with pytest.raises(ValueError, match=r"reference.period=0.0: allowed range \(0, inf\) s"):
        HelixReference(period=0.0).validate()
    VehicleParams(k_ww=0.0).validate()  # the closed end is allowed
