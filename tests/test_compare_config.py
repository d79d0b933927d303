"""The compare config file (TOML): every key read, defaults, errors naming the key and the file,
and reading it never executes a controller file."""

from __future__ import annotations

import textwrap
from pathlib import Path

import pytest

from tests.helpers.cli import one_line, run_cli
from tests.helpers.controller_files import EXAMPLE, GOOD, write
from workbench.sim.registry import ControllerSpec, controller_entries, make_controller
from workbench.study.compare_config import (
    CompareConfigError,
    check_controller_names,
    load_compare_config,
)


def test_compare_config_reads_everything(tmp_path: Path, monkeypatch) -> None:
    cfg = tmp_path / "conf" / "cmp.toml"
    cfg.parent.mkdir()
    cfg.write_text(
        textwrap.dedent(
            f"""
            seeds = 5
            jobs = 2
            quick = true
            step_budget_ms = 20
            extra_controllers = ["ctrl.py:Hold", "tdc", "{EXAMPLE}:SlidingMode"]

            [controllers.sliding_mode]
            lam = 0.8
            estimator = "kf"

            [controllers.hold]
            """
        )
    )
    config = load_compare_config(cfg)
    assert (config.seeds, config.jobs, config.quick, config.step_budget_ms) == (5, 2, True, 20.0)
    # paths as written: relative to the working directory, as on the command line
    assert config.controller_sources == ["ctrl.py:Hold", "tdc", f"{EXAMPLE}:SlidingMode"]
    assert config.controller_options == {
        "sliding_mode": {"lam": 0.8, "estimator": "kf"},
        "hold": {},
    }
    write(tmp_path, GOOD.format(name="hold"))
    monkeypatch.chdir(tmp_path)
    entries = controller_entries(config.controller_sources)
    check_controller_names(config, entries, "cfg")
    spec = ControllerSpec("sliding_mode", config.controller_options["sliding_mode"])
    assert make_controller(spec, entries).options.lam == 0.8


def test_compare_config_defaults(tmp_path: Path) -> None:
    cfg = write(tmp_path, "", "empty.toml")
    config = load_compare_config(cfg)
    assert (config.seeds, config.jobs, config.quick) == (None, None, None)
    assert config.controller_sources == [] and config.controller_options == {}


@pytest.mark.parametrize(
    ("text", "expected"),
    [
        ("seed = 3", "seed: unknown key; allowed: seeds, jobs"),
        ("seeds = 0", "seeds=0: allowed integers 1..100000"),
        ("seeds = 2.5", "seeds=2.5: allowed integers 1..100000"),
        ("jobs = true", "jobs=True: allowed integers 1..256"),
        ("quick = 'yes'", "quick='yes': allowed true or false"),
        ("step_budget_ms = -1", "step_budget_ms=-1: allowed a number > 0"),
        ("extra_controllers = 'a.py:C'", "extra_controllers='a.py:C': expected a list"),
        ("extra_controllers = ['ok', 3]", "extra_controllers[1]=3: expected a controller name"),
        ("controllers = 3", "controllers=3: expected tables [controllers.NAME]"),
        ("[controllers]\ntdc = 3", "controllers.tdc=3: expected a table of options"),
        ("[controllers.tdc]\nx = [1, 2]", "controllers.tdc.x=[1, 2]: expected a string, number"),
        ("seeds = ", "not valid TOML"),
    ],
)
def test_compare_config_errors_name_the_key(tmp_path: Path, text: str, expected: str) -> None:
    cfg = write(tmp_path, text, "c.toml")
    with pytest.raises(CompareConfigError) as info:
        load_compare_config(cfg)
    assert expected in str(info.value)
    assert str(cfg) in str(info.value)


def test_compare_config_unknown_controller_and_missing_file(tmp_path: Path) -> None:
    config = load_compare_config(write(tmp_path, "[controllers.nope]\nx = 1\n", "c.toml"))
    with pytest.raises(CompareConfigError, match="controllers.nope: unknown controller"):
        check_controller_names(config, controller_entries(), "c.toml")
    with pytest.raises(CompareConfigError, match="not found"):
        load_compare_config(tmp_path / "absent.toml")


def test_compare_config_never_executes(tmp_path: Path) -> None:
    marker = tmp_path / "ran"
    ctrl = write(tmp_path, f"open({str(marker)!r}, 'w').close()\n", "side.py")
    cfg = write(tmp_path, f'extra_controllers = ["{ctrl}:C"]\n', "c.toml")
    assert load_compare_config(cfg).controller_sources == [f"{ctrl}:C"]
    assert not marker.exists()


def test_an_unknown_extra_controller_is_named_as_the_config_key(tmp_path: Path) -> None:
    cfg = write(tmp_path, 'extra_controllers = ["nope"]\n', "c.toml")
    out = tmp_path / "r"
    rc, _, err = run_cli(["compare", "--config", str(cfg), "--quick", "--out", str(out)])
    line = one_line(err)
    assert rc == 2 and "extra_controllers[0]='nope'" in line and "--controller" not in line
    assert not out.exists()
