"""A law takes its estimator's options in their own namespace (estimator_options), checked by the
estimator's options class; the old flat names are deprecated aliases with the same numbers."""

from __future__ import annotations

import json
import sys
import textwrap
import warnings
from pathlib import Path

import numpy as np
import pytest

from controllers import estimator_registry
from controllers.base import ControllerError
from controllers.batch import batch_estimator
from controllers.estimators import EnKFEstimator
from controllers.tdc import TDCController
from workbench.cli.controller_args import option_texts, parse_option
from workbench.cli.main import main
from workbench.errors import UserError
from workbench.sim.batch import run_batch
from workbench.sim.registry import (
    ControllerSpec,
    controller_entries,
    make_controller,
    merge_options,
    options_from_text,
)
from workbench.sim.runner import run
from workbench.sim.scenario import builtin_scenario
from workbench.study.batch_tasks import group_tasks
from workbench.study.studyfile import StudyError, load_study_file, to_study
from workbench.study.tasks import plan_tasks

ROOT = Path(__file__).resolve().parents[1]
EXAMPLE = ROOT / "examples" / "sliding_mode.py"
LAWS = ["tdc", "linear", "mpc", "sliding_mode"]
ARRAYS = ("eta", "nu", "tau", "v_hat", "eta_hat")
SEEDS = [0, 5]


@pytest.fixture(scope="module")
def entries():
    return controller_entries([f"{EXAMPLE}:SlidingMode"])


def short(law: str, duration: float = 2.0):
    name = "paper-case1-mpc" if law == "mpc" else "paper-case1"
    return builtin_scenario(name).with_(duration=duration, steady_start=duration / 2)


def traces(law: str, options: dict, entries) -> list:
    """Per-seed runs, then the same seeds through the batched runner (a law without a batch
    version falls back to per-seed runs there)."""
    make = lambda: make_controller(ControllerSpec(law, options), entries)  # noqa: E731
    scenario = short(law)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DeprecationWarning)
        return [run(scenario, make(), s) for s in SEEDS] + run_batch(scenario, make, SEEDS)


def assert_identical(a, b) -> None:
    assert a.status == b.status == "ok"
    for name in ARRAYS:
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=name)


@pytest.mark.parametrize("law", LAWS)
def test_the_old_flat_name_and_estimator_options_give_identical_traces(entries, law):
    old = traces(law, {"estimator": "enkf", "n_ensemble": 20}, entries)
    new = traces(law, {"estimator": "enkf", "estimator_options": {"n_ensemble": 20}}, entries)
    for a, b in zip(old, new, strict=True):
        assert_identical(a, b)
    assert old[0].controller_options == new[0].controller_options  # the same options in force
    assert new[0].controller_options["estimator_options"]["n_ensemble"] == 20
    if law in ("tdc", "linear"):  # a law with a batch version really batched the EnKF
        assert new[2].batched and new[3].batched
    default = traces(law, {"estimator": "enkf"}, entries)
    assert not np.array_equal(default[0].v_hat, new[0].v_hat)  # N = 20 is not N = 100


@pytest.mark.parametrize("law", ["tdc", "linear", "mpc"])
def test_q_scale_of_the_classic_enkf_is_set_through_every_law(entries, law):
    options = {"estimator": "enkf_classic", "estimator_options": {"q_scale": 0.1}}
    serial_and_batched = traces(law, options, entries)
    for serial, batched in zip(serial_and_batched[:2], serial_and_batched[2:], strict=True):
        for name in ARRAYS:
            np.testing.assert_array_equal(getattr(batched, name), getattr(serial, name), name)
    assert serial_and_batched[0].controller_options["estimator_options"]["q_scale"] == 0.1
    plain = traces(law, {"estimator": "enkf_classic"}, entries)
    assert not np.allclose(plain[0].v_hat, serial_and_batched[0].v_hat)  # it reached the filter
    if law != "mpc":
        assert serial_and_batched[2].batched


def test_estimator_options_win_over_a_deprecated_flat_name_which_warns():
    with pytest.warns(DeprecationWarning, match="option n_ensemble is deprecated"):
        c = TDCController(estimator="enkf", n_ensemble=30)
    assert c.estimator.options.n_ensemble == 30
    with pytest.warns(DeprecationWarning, match=r"ignored: estimator_options.n_ensemble is given"):
        c = TDCController(estimator="enkf", n_ensemble=30, estimator_options={"n_ensemble": 40})
    assert c.estimator.options.n_ensemble == 40
    with pytest.warns(DeprecationWarning, match="ignored: estimator kf has no option n_ensemble"):
        TDCController(estimator="kf", n_ensemble=30)  # as before: a flat name it lacks is unused
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        TDCController(estimator="enkf", estimator_options={"n_ensemble": 30})  # no warning


def test_the_law_lends_its_implementation_to_its_estimator_unless_told_otherwise():
    assert TDCController(estimator="enkf", implementation="reference").estimator.options == (
        EnKFEstimator(implementation="reference").options
    )
    own = {"implementation": "drawn_statistics"}
    c = TDCController(estimator="enkf", implementation="reference", estimator_options=own)
    assert c.estimator.options.implementation == "drawn_statistics"
    assert c.options.implementation == "reference"  # the law itself still runs its reference


@pytest.mark.parametrize(
    ("options", "message"),
    [
        (
            {"estimator": "enkf_classic", "estimator_options": {"q_scale": -1.0}},
            "controller tdc: estimator enkf_classic: option estimator_options.q_scale=-1.0 out "
            "of range; allowed: 0..1e6",
        ),
        (
            {"estimator": "kf", "estimator_options": {"q_scale": 0.1}},
            "controller tdc: estimator kf: unknown option 'estimator_options.q_scale'; allowed: "
            "forecast (q_scale is an option of estimator enkf_classic)",
        ),
        (
            {"estimator": "enkf", "estimator_options": {"n_ensemble": "20"}},
            "controller tdc: estimator enkf: option estimator_options.n_ensemble='20' is not a "
            "valid int",
        ),
        (
            {"estimator_options": 3},
            "controller tdc: option estimator_options=3 is not a table",
        ),
    ],
)
def test_bad_estimator_options_are_one_line_naming_the_key_value_and_range(options, message):
    with pytest.raises(ControllerError) as info:
        make_controller(ControllerSpec("tdc", options))
    assert str(info.value).startswith(message) and "\n" not in str(info.value)


def test_cli_addresses_the_estimator_of_one_or_of_several_controllers():
    assert parse_option("estimator.q_scale=0.1") == ("", "estimator.q_scale", "0.1")
    assert parse_option("tdc.estimator.q_scale=0.1") == ("tdc", "estimator.q_scale", "0.1")
    assert parse_option("tdc.reading=literal") == ("tdc", "reading", "literal")
    assert parse_option("estimator=kf") == ("", "estimator", "kf")
    for bad in ("tdc.gain.q=1", "a.estimator.b.c=1", "estimator.=1", ".estimator.q=1"):
        with pytest.raises(UserError, match="NAME.estimator.key=value"):
            parse_option(bad)
    texts = ["tdc.estimator.q_scale=0.1", "tdc.estimator=enkf_classic", "linear.form=mrb"]
    assert option_texts(texts, ["tdc", "linear"]) == {
        "tdc": {"estimator.q_scale": "0.1", "estimator": "enkf_classic"},
        "linear": {"form": "mrb"},
    }
    with pytest.raises(UserError, match="write NAME.estimator.q_scale=0.1"):
        option_texts(["estimator.q_scale=0.1"], ["tdc", "linear"])


def test_cli_texts_are_converted_by_the_estimators_own_options_class(entries):
    texts = {"estimator": "enkf_classic", "estimator.q_scale": "0.1", "estimator.n_ensemble": "8"}
    typed = options_from_text(entries["tdc"], texts)
    assert typed == {
        "estimator": "enkf_classic",
        "estimator_options": {"q_scale": 0.1, "n_ensemble": 8},
    }
    # the estimator may come from the options the texts go on top of (a compare config)
    base = {"estimator": "enkf_classic"}
    assert options_from_text(entries["tdc"], {"estimator.q_scale": "2"}, base) == {
        "estimator_options": {"q_scale": 2.0}
    }
    assert options_from_text(entries["enkf_tde"], {"n_ensemble": "5"}) == {"n_ensemble": 5}
    with pytest.raises(
        ControllerError, match=r"estimator_options.q_scale='x' is not a valid float"
    ):
        options_from_text(entries["tdc"], {"estimator": "enkf_classic", "estimator.q_scale": "x"})
    with pytest.raises(ControllerError, match="carries no estimator"):
        options_from_text(_bare_entry(), {"estimator.q": "1"})
    merged = merge_options({"estimator_options": {"q_scale": 0.1, "n_ensemble": 8}}, typed)
    assert merged["estimator_options"] == {"q_scale": 0.1, "n_ensemble": 8}


def _bare_entry():
    """A controller with declared options but no estimator."""
    from workbench.sim.registry import ControllerEntry

    class NoEstimator:
        name = "plain"

        def __init__(self, gain: float = 1.0) -> None: ...

        def reset(self, ctx): ...

        def step(self, obs): ...

    return ControllerEntry("plain", NoEstimator, "test")


def test_cli_run_with_an_estimator_option_and_its_error(tmp_path: Path, capsys):
    toml = tmp_path / "s.toml"
    toml.write_text('base = "paper-case1"\nduration = 1.0\nsteady_start = 0.5\n')
    argv = ["run", "--scenario", str(toml), "--controller", "tdc", "--json"]
    argv += ["--controller-opt", "estimator=enkf_classic", "--controller-opt"]
    assert main([*argv, "estimator.q_scale=0.1"]) == 0
    assert json.loads(capsys.readouterr().out)["options"]["estimator_options"]["q_scale"] == 0.1
    assert main([*argv, "estimator.q_scale=-3"]) == 2
    err = capsys.readouterr().err.strip()
    assert err == (
        "error: controller tdc: estimator enkf_classic: option "
        "estimator_options.q_scale=-3.0 out of range; allowed: 0..1e6"
    )


def test_list_verbose_shows_estimator_options_and_batch_versions(capsys):
    assert main(["list", "--verbose"]) == 0
    out = capsys.readouterr().out
    estimators = out[out.index("\nEstimators") :]
    classic = estimators[estimators.index("enkf_classic") :]
    assert "batch version: yes" in classic and "q_scale" in classic
    tdc = out[out.index("  tdc ") : out.index("  enkf_tde ")]
    assert "batch version: yes, with an estimator that has a batch version" in tdc
    assert "estimator_options" in tdc and "n_ensemble             deprecated" in tdc
    mpc = out[out.index("  mpc ") : out.index("\nEstimators")]
    assert "batch version: no: runs per seed" in mpc


STUDY = """
title = "estimator options"
seeds = 2
[[scenario]]
label = "case 1"
base = "paper-case1"
duration = 1.0
steady_start = 0.5
[[controller]]
label = "classic"
name = "tdc"
options = { estimator = "enkf_classic" }
estimator_options = { q_scale = 0.1 }
[[sweep]]
field = "controller.classic.estimator_options.n_ensemble"
values = [10, 20]
"""


def test_study_file_takes_estimator_options_and_sweeps_them(tmp_path: Path):
    path = tmp_path / "study.toml"
    path.write_text(STUDY)
    cells = to_study(load_study_file(path)).experiments[0].cells
    assert [c.spec.options for c in cells] == [
        {"estimator": "enkf_classic", "estimator_options": {"q_scale": 0.1, "n_ensemble": n}}
        for n in (10, 20)
    ]
    assert cells[0].spec.display == "classic"
    path.write_text(STUDY.replace("q_scale = 0.1", "q_scale = -1.0"))
    with pytest.raises(StudyError, match=r"estimator_options.q_scale=-1.0 out of range; allowed"):
        load_study_file(path)
    path.write_text(STUDY.replace("values = [10, 20]", "values = [10, 1]"))
    with pytest.raises(StudyError, match=r"value 1: .*estimator_options.n_ensemble=1 out of range"):
        load_study_file(path)
    both = 'options = { estimator = "enkf_classic", estimator_options = { q_scale = 1.0 } }'
    path.write_text(STUDY.replace('options = { estimator = "enkf_classic" }', both))
    with pytest.raises(StudyError, match="estimator_options: given twice"):
        load_study_file(path)


def test_spec_keys_do_not_depend_on_the_order_of_estimator_options():
    a = ControllerSpec("tdc", {"estimator_options": {"q_scale": 0.1, "n_ensemble": 8}})
    b = ControllerSpec("tdc", {"estimator_options": {"n_ensemble": 8, "q_scale": 0.1}})
    assert a.key() == b.key() == "tdc[estimator_options={'n_ensemble': 8, 'q_scale': 0.1}]"
    flat = ControllerSpec("enkf_tde", {"n_ensemble": 50, "forecast": "tde"})
    assert flat.key() == "enkf_tde[forecast='tde',n_ensemble=50]"  # flat keys as before


# --- an estimator without a batch version, and variants of one that has it ---------------------

LONE = '''
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class LoneOptions:
    gain: float = 0.5


class Lone:
    """A fixed-gain blend with no batch version."""

    name = "lone"
    options_class = LoneOptions
    description = "fixed blend, per seed only"

    def __init__(self, gain=0.5):
        self.gain = gain

    def reset(self, ctx):
        return None

    def update(self, z, prediction, oracle_v_prev=None):
        return self.gain * np.asarray(z) + (1.0 - self.gain) * np.asarray(prediction)
'''


@pytest.fixture
def lone(tmp_path: Path, monkeypatch):
    (tmp_path / "lone_filter.py").write_text(textwrap.dedent(LONE))
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.setitem(estimator_registry.BUILTINS, "lone", ("lone_filter", "Lone"))
    yield
    sys.modules.pop("lone_filter", None)


def test_an_estimator_without_a_batch_version_runs_per_seed_and_says_so(lone, entries):
    ctrl = make_controller(ControllerSpec("tdc", {"estimator": "lone"}), entries)
    assert not ctrl.batch_supported()
    assert ctrl.batch_unsupported() == "estimator lone has no batch version"
    spec = ControllerSpec("tdc", {"estimator": "lone", "estimator_options": {"gain": 0.3}}, "L")
    make = lambda: make_controller(spec, entries)  # noqa: E731
    scenario = short("tdc")
    batched = run_batch(scenario, make, SEEDS)
    assert not any(t.batched for t in batched)
    for b, s in zip(batched, [run(scenario, make(), seed) for seed in SEEDS], strict=True):
        assert_identical(b, s)
    from workbench.study.experiments import Cell, Experiment

    cells = (
        Cell({"c": "L"}, scenario, spec, (0, 1)),
        Cell({"c": "TDC"}, scenario, ControllerSpec("tdc", {}, "TDC"), (0, 1)),
        Cell({"c": "MPC"}, short("mpc"), ControllerSpec("mpc", {}, "MPC"), (0, 1)),
    )
    exp = Experiment("x", "x", "", "rms", cells, verdict=False)
    per_seed: dict[str, str] = {}
    units = group_tasks(plan_tasks([exp], "v", (), None, None), per_seed=per_seed)
    assert per_seed == {
        "L": "estimator lone has no batch version",
        "MPC": "the controller has no batch version",
    }
    assert len(units) == 5  # L and MPC per seed (2 + 2), TDC's two seeds as one batch


def test_a_variant_of_an_estimator_keeps_its_batch_version_only_if_it_changes_nothing():
    class Renamed(EnKFEstimator):
        name = "renamed"

    class Changed(EnKFEstimator):
        name = "changed"

        def update(self, z, prediction, oracle_v_prev=None):
            return super().update(z, prediction, oracle_v_prev)

    assert batch_estimator(Renamed()) is not None
    assert batch_estimator(Changed()) is None  # not batched with its parent's arithmetic
    assert estimator_registry.float_update(Changed()).__name__ == "update_floats"
    assert not estimator_registry._fast_path_of(Changed)  # its update, wrapped
    recording = EnKFEstimator()
    recording.record_gains = True
    assert batch_estimator(recording) is None  # declines: the batch keeps no gains


def test_the_old_estimator_for_still_builds_a_laws_estimator_with_a_warning():
    from dataclasses import dataclass

    @dataclass(frozen=True)
    class OldLawOptions:  # a law written against the old API: flat n_ensemble, no namespace
        estimator: str = "enkf"
        n_ensemble: int = 100

    with pytest.warns(DeprecationWarning, match="estimator_for.*is deprecated"):
        est = estimator_registry.estimator_for(OldLawOptions(n_ensemble=12), ("n_ensemble",), "x")
    assert est.options.n_ensemble == 12
