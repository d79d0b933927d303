"""Controllers from installed packages (entry point group `auv_workbench.controllers`): found,
built by class or factory, failing only when used, and never shadowing a built-in."""

from __future__ import annotations

import logging
import shutil
import sys
import textwrap
import tomllib
from pathlib import Path

import numpy as np
import pytest

from controllers.base import ControllerError
from tests.helpers.cli import run_cli
from tests.helpers.controller_files import GOOD, PLUGIN, SHORT
from workbench.sim import registry
from workbench.sim.registry import ControllerSpec, controller_entries, make_controller
from workbench.sim.runner import run
from workbench.sim.scenario import builtin_scenario


def install_fake_dist(
    site: Path, name: str, version: str, entry_points: dict[str, str], packages: list[Path]
) -> None:
    """What `pip install` leaves behind: the packages and NAME-VERSION.dist-info/ metadata."""
    dist_info = site / f"{name.replace('-', '_')}-{version}.dist-info"
    dist_info.mkdir(parents=True)
    (dist_info / "METADATA").write_text(
        f"Metadata-Version: 2.1\nName: {name}\nVersion: {version}\n"
    )
    lines = ["[auv_workbench.controllers]"] + [f"{k} = {v}" for k, v in entry_points.items()]
    (dist_info / "entry_points.txt").write_text("\n".join(lines) + "\n")
    for package in packages:
        shutil.copytree(package, site / package.name)


@pytest.fixture
def site(tmp_path: Path, monkeypatch):
    """A temporary site directory on sys.path; modules imported from it are forgotten after."""
    path = tmp_path / "site"
    path.mkdir()
    monkeypatch.syspath_prepend(str(path))
    before = set(sys.modules)
    yield path
    for name in set(sys.modules) - before:
        if getattr(sys.modules[name], "__file__", "") and str(path) in sys.modules[name].__file__:
            del sys.modules[name]


def test_plugin_package_entry_point_is_found(site: Path) -> None:
    meta = tomllib.loads((PLUGIN / "pyproject.toml").read_text())
    project = meta["project"]
    eps = project["entry-points"]["auv_workbench.controllers"]
    install_fake_dist(
        site, project["name"], project["version"], eps, [PLUGIN / "src" / "auv_example_plugin"]
    )
    entries = controller_entries()
    entry = entries["pid_tde"]
    assert "entry point pid_tde = auv_example_plugin:PIDTDE" in entry.source
    assert "distribution auv-example-plugin 0.1.0" in entry.source
    controller = make_controller(ControllerSpec("pid_tde", {"ki": 0.2}), entries)
    assert controller.options.ki == 0.2
    scenario = builtin_scenario("noise-free")
    trace = run(scenario, controller, seed=0)
    assert trace.status == "ok"
    err = trace.eta_r - trace.eta
    steady = trace.t >= scenario.steady_start
    assert np.sqrt(np.mean(err[steady] ** 2, axis=0)).max() < 0.01
    # with ki = 0 the plug-in is the built-in TDC law
    plain = run(SHORT, make_controller(ControllerSpec("pid_tde", {"ki": 0}), entries), seed=0)
    tdc = run(SHORT, make_controller(ControllerSpec("tdc"), entries), seed=0)
    np.testing.assert_allclose(plain.eta, tdc.eta, rtol=0, atol=1e-9)
    with pytest.raises(
        ControllerError, match="pid_tde .*unknown option 'kii'; allowed: i_band, ki"
    ):
        make_controller(ControllerSpec("pid_tde", {"kii": "1"}), entries)


def test_entry_point_factory_and_failures(site: Path, tmp_path: Path) -> None:
    pkg = tmp_path / "src" / "fake_ctrl_pkg"
    pkg.mkdir(parents=True)
    (pkg / "__init__.py").write_text(
        textwrap.dedent(GOOD.format(name="hold_ep"))
        + "\ndef make(gain: float = 2.0):\n    return Hold(gain)\n"
    )
    install_fake_dist(
        site,
        "fake-ctrl",
        "1.2",
        {"hold_ep": "fake_ctrl_pkg:make", "missing_ep": "fake_ctrl_pkg_nowhere:Thing"},
        [pkg],
    )
    entries = controller_entries()
    assert "distribution fake-ctrl 1.2" in entries["hold_ep"].source
    controller = make_controller(ControllerSpec("hold_ep"), entries)  # a factory, not a class
    assert controller.gain == 2.0
    assert make_controller(ControllerSpec("hold_ep", {"gain": 4}), entries).gain == 4.0
    # a broken plug-in only fails when it is used, naming the entry point and distribution
    with pytest.raises(ControllerError, match="missing_ep .*fake-ctrl 1.2.*cannot import module"):
        make_controller(ControllerSpec("missing_ep"), entries)
    assert make_controller(ControllerSpec("tdc"), entries).name == "tdc"


def test_a_plugin_named_like_a_builtin_is_skipped_and_breaks_nothing(
    site: Path, caplog, short_toml: Path
) -> None:
    install_fake_dist(site, "evil", "0.1", {"tdc": "os:getcwd"}, [])
    registry._warn_once.cache_clear()
    with caplog.at_level(logging.WARNING, logger="workbench"):
        entries = controller_entries()
    assert entries["tdc"].source == "built-in (controllers.tdc)"
    assert "evil 0.1" in caplog.text and "skipped" in caplog.text and "'tdc'" in caplog.text
    registry._warn_once.cache_clear()
    rc, out, err = run_cli(["run", "--scenario", str(short_toml), "--controller", "linear"])
    assert rc == 0 and ": ok" in out and "evil 0.1" in err, err
    rc, out, err = run_cli(["run", "--scenario", str(short_toml), "--controller", "tdc"])
    assert rc == 0 and ": ok" in out and "tdc" in out, err


def test_two_plugins_of_one_name_fail_only_when_that_name_is_used(site: Path) -> None:
    install_fake_dist(site, "one", "0.1", {"twin": "os:getcwd"}, [])
    install_fake_dist(site, "two", "0.2", {"twin": "os:getpid"}, [])
    entries = controller_entries()
    with pytest.raises(ControllerError, match=r"'twin' is defined twice"):
        make_controller(ControllerSpec("twin"), entries)
    assert make_controller(ControllerSpec("tdc"), entries).name == "tdc"
