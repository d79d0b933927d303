"""One estimator registry for every law: built-ins, plug-ins by entry point, clear errors."""

from __future__ import annotations

import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

from controllers.base import ControllerError
from controllers.estimator_registry import (
    BUILTINS,
    ENTRY_POINT_GROUP,
    estimator_entries,
    estimator_names,
    make_estimator,
)
from controllers.tdc import TDCController
from tests.helpers.estimators import small_ensemble
from workbench.sim.registry import ControllerSpec, controller_entries, make_controller
from workbench.sim.runner import run
from workbench.sim.scenario import builtin_scenario

ROOT = Path(__file__).resolve().parents[1]
EXAMPLE = ROOT / "examples" / "sliding_mode.py"
LAWS = ["tdc", "linear", "mpc", "sliding_mode"]


def short(law: str):
    """5 s of noise case 1 (the MPC's variant of it for the MPC)."""
    name = "paper-case1-mpc" if law == "mpc" else "paper-case1"
    return builtin_scenario(name).with_(duration=5.0, steady_start=2.5)


@pytest.fixture(scope="module")
def entries():
    return controller_entries([f"{EXAMPLE}:SlidingMode"])


def test_builtins_are_registered_with_options_and_description():
    assert set(BUILTINS) <= set(estimator_names())
    assert {"raw", "enkf", "kf", "enkf_classic"} <= set(BUILTINS)
    for name, entry in estimator_entries().items():
        if name in BUILTINS:
            assert entry.description and entry.options_class is not None
    assert make_estimator("enkf", n_ensemble=20).options.n_ensemble == 20
    with pytest.raises(ControllerError, match="estimator kf: unknown option 'n_ensemble'"):
        make_estimator("kf", n_ensemble=20)


@pytest.mark.parametrize("estimator", sorted(BUILTINS))
@pytest.mark.parametrize("law", LAWS)
def test_every_estimator_works_with_every_law(entries, law: str, estimator: str) -> None:
    options = {"estimator": estimator, "estimator_options": small_ensemble(estimator)}
    controller = make_controller(ControllerSpec(law, options), entries)
    trace = run(short(law), controller, seed=1)
    assert trace.status == "ok", trace.reason
    for name in ("eta", "tau", "v_hat", "eta_hat"):
        assert np.all(np.isfinite(getattr(trace, name))), name


@pytest.mark.parametrize("law", LAWS)
def test_unknown_estimator_names_the_field_and_the_choices(entries, law: str) -> None:
    with pytest.raises(ControllerError) as info:
        make_controller(ControllerSpec(law, {"estimator": "ukf"}), entries)
    message = str(info.value)
    assert f"controller {law}" in message and "option estimator='ukf' not allowed" in message
    assert "raw, enkf, kf, enkf_classic" in message


def test_estimator_options_are_checked_by_the_estimator(entries) -> None:
    spec = ControllerSpec("tdc", {"estimator": "enkf", "estimator_options": {"n_ensemble": 1}})
    with pytest.raises(
        ControllerError, match="controller tdc: estimator enkf: option estimator_options.n_ensemble"
    ):
        make_controller(spec, entries)


# --- plug-ins ------------------------------------------------------------------------------------

PLUGIN = '''
from dataclasses import dataclass

import numpy as np

from controllers.base import require


@dataclass(frozen=True)
class BlendOptions:
    weight: float = 0.5  # on the measurement
    forecast: str = "tde"  # declared, so a law's `forecast` is handed over

    def validate(self, owner):
        require(0.0 <= self.weight <= 1.0, owner, "weight", self.weight, "[0, 1]")


class Blend:
    """v_hat = w z + (1 - w) prediction: a fixed-gain observer (no update_floats on purpose)."""

    name = "blend"
    options_class = BlendOptions
    description = "fixed blend of measurement and prediction"

    def __init__(self, weight=0.5, forecast="tde"):
        self.weight, self.forecast = weight, forecast

    def reset(self, ctx):
        self.calls = 0

    def update(self, z, prediction, oracle_v_prev=None):
        self.calls += 1
        return self.weight * np.asarray(z) + (1.0 - self.weight) * np.asarray(prediction)


class Nameless:
    name = "other"
    options_class = BlendOptions

    def reset(self, ctx): ...

    def update(self, z, prediction, oracle_v_prev=None):
        return z
'''


def install_fake_dist(site: Path, name: str, entry_points: dict[str, str], module: str) -> None:
    """What `pip install` leaves behind: a module and NAME-VERSION.dist-info/ metadata."""
    dist_info = site / f"{name}-0.1.dist-info"
    dist_info.mkdir(parents=True)
    (dist_info / "METADATA").write_text(f"Metadata-Version: 2.1\nName: {name}\nVersion: 0.1\n")
    lines = [f"[{ENTRY_POINT_GROUP}]"] + [f"{k} = {v}" for k, v in entry_points.items()]
    (dist_info / "entry_points.txt").write_text("\n".join(lines) + "\n")
    (site / f"{module}.py").write_text(textwrap.dedent(PLUGIN))


@pytest.fixture
def site(tmp_path: Path, monkeypatch):
    """A temporary site directory on sys.path; modules imported from it are forgotten after."""
    path = tmp_path / "site"
    path.mkdir()
    monkeypatch.syspath_prepend(str(path))
    yield path
    sys.modules.pop("fake_filters", None)


def test_entry_point_estimator_is_found_and_usable_by_tdc(site: Path) -> None:
    install_fake_dist(site, "fake_filters", {"blend": "fake_filters:Blend"}, "fake_filters")
    assert "blend" in estimator_names()
    entry = estimator_entries()["blend"]
    assert "entry point blend = fake_filters:Blend" in entry.source
    assert "distribution fake_filters 0.1" in entry.source
    assert entry.description == "fixed blend of measurement and prediction"
    controller = TDCController(estimator="blend", estimator_options={"forecast": "oracle"})
    assert controller.estimator.forecast == "oracle"  # a declared option is handed over
    trace = run(short("tdc"), controller, seed=0)
    assert trace.status == "ok" and controller.estimator.calls == trace.n_done
    assert np.all(np.isfinite(trace.tau))
    # the plug-in's options class checks what it is given
    assert make_estimator("blend", weight=0.25).weight == 0.25
    with pytest.raises(ControllerError, match="unknown option 'gain'; allowed: forecast, weight"):
        make_estimator("blend", gain=1)
    with pytest.raises(ControllerError, match=r"estimator blend: option weight=2.0 out of range"):
        make_estimator("blend", weight=2)
    # and unknown names now list it too
    with pytest.raises(ControllerError, match="choose one of raw, enkf, kf, enkf_classic, blend"):
        TDCController(estimator="nope")


def test_entry_point_failures_are_clear(site: Path) -> None:
    install_fake_dist(
        site,
        "fake_filters",
        {"other_name": "fake_filters:Nameless", "gone": "fake_filters_nowhere:X"},
        "fake_filters",
    )
    with pytest.raises(ControllerError, match="estimator other_name .*name='other'"):
        TDCController(estimator="other_name")
    with pytest.raises(ControllerError, match="estimator gone .*fake_filters 0.1.*cannot load"):
        TDCController(estimator="gone")
    assert TDCController(estimator="kf").estimator.name == "kf"


def test_entry_point_may_not_take_a_builtin_name(site: Path) -> None:
    install_fake_dist(site, "evil", {"kf": "fake_filters:Blend"}, "fake_filters")
    with pytest.raises(ControllerError, match="'kf' is defined twice: by built-in and by entry"):
        estimator_entries()


def test_a_variant_of_the_enkf_is_never_compiled_with_its_parents_arithmetic() -> None:
    """The TDC law runs the EnKF's update compiled (`gain_row`) only for the class that
    declares it: a subclass that rewrites the update, or a law that rewrites the plain-float
    step, runs its own code, and its numbers differ from the parent's."""
    from controllers.enkf_tde import EnKFTDEController
    from controllers.estimator_registry import gain_row_of
    from controllers.estimators import EnKFEstimator

    class Damped(EnKFEstimator):
        def update_floats(self, z, prediction, oracle_v_prev=None):
            return [0.5 * v for v in super().update_floats(z, prediction, oracle_v_prev)]

    class Slower(EnKFTDEController):
        def _step_fast(self, obs):
            return 0.5 * super()._step_fast(obs)

    assert gain_row_of(EnKFEstimator()) is not None
    assert gain_row_of(Damped()) is None
    sc = builtin_scenario("paper-case1").with_(duration=1.0, steady_start=0.5)
    plain, slower = run(sc, EnKFTDEController(), 0), run(sc, Slower(), 0)
    assert Slower()._kernel is None and EnKFTDEController()._kernel is not None
    assert not np.array_equal(slower.tau, plain.tau)
