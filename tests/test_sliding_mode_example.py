"""The worked example of docs/adding-a-controller.md (examples/sliding_mode.py) does what the
document says: it tracks, pairs with an estimator, and is deterministic per seed."""

from __future__ import annotations

import numpy as np

from tests.helpers.controller_files import EXAMPLE
from workbench.sim.registry import ControllerSpec, controller_entries, make_controller
from workbench.sim.runner import run
from workbench.sim.scenario import builtin_scenario


def test_worked_example_tracks_the_paper_reference_noise_free() -> None:
    """Stated in docs/adding-a-controller.md: steady RMS < 5 mm per axis, noise-free, 100 s."""
    scenario = builtin_scenario("noise-free")
    entries = controller_entries([f"{EXAMPLE}:SlidingMode"])
    trace = run(scenario, make_controller(ControllerSpec("sliding_mode"), entries), seed=0)
    assert trace.status == "ok"
    err = trace.eta_r - trace.eta
    steady = trace.t >= scenario.steady_start
    rms_steady = np.sqrt(np.mean(err[steady] ** 2, axis=0))
    rms_whole = np.sqrt(np.mean(err**2, axis=0))
    assert np.all(rms_steady < 0.005), rms_steady
    assert np.all(rms_whole < [0.01, 0.15, 0.5]), rms_whole  # y, z: the 1 m and 5 m start-up steps
    assert 0.5 < trace.info["in_boundary_layer"] <= 1.0


def test_worked_example_with_kalman_estimator_under_noise() -> None:
    scenario = builtin_scenario("paper-case1").with_(duration=20.0, steady_start=10.0)
    entries = controller_entries([f"{EXAMPLE}:SlidingMode"])
    raw = run(scenario, make_controller(ControllerSpec("sliding_mode"), entries), seed=1)
    kf = run(
        scenario,
        make_controller(ControllerSpec("sliding_mode", {"estimator": "kf"}), entries),
        seed=1,
    )
    assert raw.status == kf.status == "ok"
    assert kf.controller_options["estimator"] == "kf"
    # the filter smooths the command: the force the noise drives is smaller
    assert np.std(np.diff(kf.tau, axis=0)) < np.std(np.diff(raw.tau, axis=0))


def test_worked_example_is_deterministic_per_seed() -> None:
    """The EnKF variant draws only from ctx.rng: same seed, same numbers, bit for bit."""
    scenario = builtin_scenario("paper-case1").with_(duration=5.0, steady_start=2.0)
    entries = controller_entries([f"{EXAMPLE}:SlidingMode"])
    spec = ControllerSpec(
        "sliding_mode", {"estimator": "enkf", "estimator_options": {"n_ensemble": 20}}
    )
    a, b, c = (run(scenario, make_controller(spec, entries), seed=s) for s in (3, 3, 4))
    np.testing.assert_array_equal(a.tau, b.tau)
    assert not np.array_equal(a.tau, c.tau)
