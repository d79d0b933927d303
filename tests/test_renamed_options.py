"""Renamed options and values keep working, with a DeprecationWarning naming the new spelling:
the EnKF's `batch` is `gain_steps` (how many steps' gains are computed stacked; seeds stepped
together are the other "batch") and `implementation="sufficient"` is "drawn_statistics" (it
changes the numbers, which "fast" and "reference" do not)."""

from __future__ import annotations

import warnings

import pytest

from controllers.base import ControllerError
from controllers.enkf_tde import EnKFTDEController
from controllers.estimators import EnKFEstimator
from controllers.tdc import TDCController
from workbench.sim.registry import (
    ControllerSpec,
    builtin_entries,
    make_controller,
    options_from_text,
)


def test_the_old_name_of_gain_steps_warns_and_sets_it() -> None:
    with pytest.warns(DeprecationWarning, match=r"option batch is deprecated \(write gain_steps\)"):
        enkf = EnKFEstimator(batch=8)
    assert enkf.options.gain_steps == 8
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert EnKFEstimator(gain_steps=8).options == enkf.options  # the new name: no warning


def test_old_and_new_name_together_keep_the_new_one() -> None:
    with pytest.warns(DeprecationWarning, match="ignored: gain_steps is given too"):
        enkf = EnKFEstimator(batch=8, gain_steps=16)
    assert enkf.options.gain_steps == 16


def test_the_old_value_of_drawn_statistics_warns_in_the_estimator_and_the_law() -> None:
    with pytest.warns(DeprecationWarning, match="implementation='drawn_statistics'"):
        enkf = EnKFEstimator(implementation="sufficient")
    assert enkf.options.implementation == "drawn_statistics"
    with pytest.warns(DeprecationWarning, match="implementation='drawn_statistics'"):
        law = TDCController(estimator="enkf", implementation="sufficient")
    assert law.options.implementation == "drawn_statistics"
    assert law.estimator.options.implementation == "drawn_statistics"  # lent, renamed


def test_an_unknown_value_is_still_refused() -> None:
    with pytest.raises(ControllerError, match="implementation='sufficent' not allowed"):
        EnKFEstimator(implementation="sufficent")


def test_old_names_reach_the_estimator_through_the_registry_and_the_command_line() -> None:
    spec = ControllerSpec(
        "enkf_tde", {"estimator_options": {"batch": 8}, "implementation": "sufficient"}
    )
    with pytest.warns(DeprecationWarning) as caught:
        law = make_controller(spec)
    assert law.estimator.options.gain_steps == 8
    assert law.estimator.options.implementation == "drawn_statistics"
    texts = {str(w.message) for w in caught}
    assert any("write gain_steps" in t for t in texts), texts
    entry = builtin_entries()["enkf_tde"]
    converted = options_from_text(entry, {"estimator.batch": "8"})
    assert converted == {"estimator_options": {"batch": 8}}  # an int, by gain_steps' type


def test_the_renamed_options_give_the_same_filter_as_the_new_ones() -> None:
    with pytest.warns(DeprecationWarning):
        old = EnKFTDEController(estimator_options={"batch": 8, "implementation": "sufficient"})
    new = EnKFTDEController(
        estimator_options={"gain_steps": 8, "implementation": "drawn_statistics"}
    )
    assert old.options == new.options
    assert old.estimator.options == new.estimator.options
