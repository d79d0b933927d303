"""The public plug-in API (controllers.api) is a promise: plug-ins written against it alone run
in `run`, `check-controller` and a study; a moved name still works from its old place and
warns; a public name cannot disappear without a CHANGELOG.md entry."""

from __future__ import annotations

import ast
import json
import re
import warnings
from pathlib import Path

import numpy as np
import pytest

import controllers.api as api
from tests.helpers import ROOT
from tests.helpers.cli import run_cli
from tests.helpers.controller_files import EXAMPLE
from workbench.sim.batch import run_batch, supports_batch
from workbench.sim.registry import ControllerSpec, controller_entries, make_controller
from workbench.sim.runner import run
from workbench.sim.scenario import builtin_scenario

PLUGINS = ROOT / "tests" / "plugins"
NAMES = PLUGINS / "public_names.txt"
CHANGELOG = ROOT / "CHANGELOG.md"
# the plug-ins written against the public API: (file, class)
PUBLIC_PLUGINS = [
    (EXAMPLE, "SlidingMode"),
    (PLUGINS / "filtered_pd.py", "FilteredPD"),
    (PLUGINS / "batch_pd.py", "BatchPD"),
]
SHORT = builtin_scenario("paper-case1").with_(duration=1.0, steady_start=0.5)


def recorded_names() -> list[str]:
    lines = NAMES.read_text().splitlines()
    return [s.strip() for s in lines if s.strip() and not s.startswith("#")]


def removed_in_changelog(text: str) -> set[str]:
    """Every `name` in backticks under a '### Removed' heading of CHANGELOG.md."""
    names: set[str] = set()
    for section in re.split(r"^### ", text, flags=re.M)[1:]:
        heading, _, body = section.partition("\n")
        if heading.strip() == "Removed":
            names |= set(re.findall(r"`([A-Za-z_][A-Za-z0-9_]*)", body))
    return names


def unannounced_removals(recorded: list[str], public: list[str], changelog: str) -> list[str]:
    """Recorded public names that left __all__ without a 'Removed' entry in the changelog."""
    gone = set(recorded) - set(public)
    return sorted(gone - removed_in_changelog(changelog))


def test_every_public_name_is_recorded_and_exists() -> None:
    added = sorted(set(api.__all__) - set(recorded_names()))
    assert not added, f"add {added} to {NAMES.name} and to CHANGELOG.md under '### Added'"
    for name in api.__all__:
        assert hasattr(api, name), name


def test_no_public_name_removed_without_a_changelog_entry() -> None:
    missing = unannounced_removals(recorded_names(), list(api.__all__), CHANGELOG.read_text())
    assert not missing, f"{missing} left controllers.api without a '### Removed' entry"


def test_the_removal_check_catches_a_silent_removal() -> None:
    """The check above can fail: a name gone from __all__ is caught until the changelog says."""
    public = [n for n in api.__all__ if n != "make_estimator"]
    text = CHANGELOG.read_text()
    assert unannounced_removals(recorded_names(), public, text) == ["make_estimator"]
    text += "\n## [9.0.0]\n\n### Removed\n- `make_estimator`: gone.\n"
    assert unannounced_removals(recorded_names(), public, text) == []


def test_api_version_is_semantic_and_in_the_changelog() -> None:
    assert re.fullmatch(r"\d+\.\d+\.\d+", api.API_VERSION)
    assert f"`API_VERSION` {api.API_VERSION}" in CHANGELOG.read_text()


def test_project_version_is_a_changelog_release() -> None:
    version = re.search(r'^version = "([^"]+)"', (ROOT / "pyproject.toml").read_text(), re.M)
    assert version and re.fullmatch(r"\d+\.\d+\.\d+", version[1])
    assert f"## [{version[1]}]" in CHANGELOG.read_text()


@pytest.mark.parametrize("path", [p for p, _ in PUBLIC_PLUGINS], ids=lambda p: p.name)
def test_plugins_import_only_the_public_api(path: Path) -> None:
    tree = ast.parse(path.read_text())
    imported = {
        node.module for node in ast.walk(tree) if isinstance(node, ast.ImportFrom) and node.module
    } | {a.name for node in ast.walk(tree) if isinstance(node, ast.Import) for a in node.names}
    ours = {m for m in imported if m.split(".")[0] in ("controllers", "workbench")}
    assert ours == {"controllers.api"}, ours


@pytest.mark.parametrize(("path", "cls"), PUBLIC_PLUGINS, ids=lambda v: str(v).split("/")[-1])
def test_plugin_runs_on_the_command_line(path: Path, cls: str) -> None:
    rc, out, err = run_cli(
        ["run", "--scenario", "paper-case1", "--controller", f"{path}:{cls}", "--json"]
    )
    assert rc == 0, err
    assert json.loads(out)["status"] == "ok"


@pytest.mark.serial  # check-controller's step-time check bounds wall-clock percentiles by T
@pytest.mark.parametrize(("path", "cls"), PUBLIC_PLUGINS, ids=lambda v: str(v).split("/")[-1])
def test_plugin_passes_check_controller(path: Path, cls: str) -> None:
    rc, out, err = run_cli(["check-controller", f"{path}:{cls}", "--duration", "0.5"])
    assert rc == 0, out + err
    assert f"plug-in API {api.API_VERSION}" in err
    assert "deprecated" not in err


def test_plugins_run_in_a_study(tmp_path: Path) -> None:
    from workbench.study.api import run_study

    study = {
        "title": "plug-ins",
        "seeds": 2,
        "scenario": [
            {"label": "short", "base": "paper-case1", "duration": 1.0, "steady_start": 0.5}
        ],
        "controller": [{"label": cls, "name": f"{path}:{cls}"} for path, cls in PUBLIC_PLUGINS],
    }
    runs = run_study(study, out=tmp_path / "out", timing_reps=1)
    assert len(runs) == 2 * len(PUBLIC_PLUGINS)
    assert set(runs["status"]) == {"ok"}, runs[["controller", "status"]]


def test_batch_plugin_batches_and_equals_its_per_seed_runs() -> None:
    entries = controller_entries([f"{PLUGINS / 'batch_pd.py'}:BatchPD"])

    def factory() -> object:
        return make_controller(ControllerSpec("batch_pd"), entries)

    assert supports_batch(factory())
    batched = run_batch(SHORT, factory, [0, 1, 2])
    for seed, trace in zip([0, 1, 2], batched, strict=True):
        np.testing.assert_array_equal(trace.eta, run(SHORT, factory(), seed=seed).eta)


def test_estimator_plugin_uses_the_estimator_it_names() -> None:
    entries = controller_entries([f"{PLUGINS / 'filtered_pd.py'}:FilteredPD"])
    kf = run(SHORT, make_controller(ControllerSpec("filtered_pd"), entries), seed=1)
    raw_spec = ControllerSpec("filtered_pd", {"estimator": "raw"})
    raw = run(SHORT, make_controller(raw_spec, entries), seed=1)
    assert kf.status == raw.status == "ok"
    assert not np.array_equal(kf.tau, raw.tau)  # the filter changes the commands


def test_moved_name_works_from_its_old_place_and_warns() -> None:
    import controllers.estimators as old

    with pytest.warns(DeprecationWarning, match="controllers.api"):
        make = old.make_estimator
    assert make is api.make_estimator
    with pytest.warns(DeprecationWarning, match="estimator_names"):
        assert api.estimator_names() == old.ESTIMATORS
    with pytest.raises(AttributeError):
        _ = old.no_such_name


@pytest.mark.serial  # check-controller's step-time check bounds wall-clock percentiles by T
def test_check_controller_warns_about_a_deprecated_import(tmp_path: Path) -> None:
    plugin = tmp_path / "old_import.py"  # a path of its own: loaded afresh, never cached
    plugin.write_text((PLUGINS / "old_import.py").read_text())
    rc, out, err = run_cli(["check-controller", f"{plugin}:OldImport", "--duration", "0.5"])
    assert rc == 0, out + err
    warning = [line for line in err.splitlines() if line.startswith("warning:")]
    assert len(warning) == 1, err
    assert "old_import.py, line 8" in warning[0], warning
    assert "make_estimator" in warning[0] and "controllers.api" in warning[0]


def test_old_import_plugin_runs_quietly_in_run() -> None:
    """The deprecated import still works where warnings are not shown."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DeprecationWarning)
        rc, out, err = run_cli(
            [
                "run",
                "--scenario",
                "noise-free",
                "--controller",
                f"{PLUGINS}/old_import.py:OldImport",
            ]
        )
    assert rc == 0, err
