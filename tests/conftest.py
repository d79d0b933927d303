"""Shared test settings.

Hypothesis profiles: `ci` (the default, used by `make test` and `.ci/run`) derandomizes every
property test and keeps no example database, so the suite draws the same examples on every
machine and every run; `explore` (`make test-explore`) draws new random examples each time, to
look for new failures by hand. Pick one with `--hypothesis-profile NAME`.

Fixtures used by several test files live here; helpers imported by name in `tests/helpers/`.

Parallel runs (`make test`: pytest-xdist, `-n 2 --dist loadgroup`): the tests of one file run
in one worker, so a module-scoped fixture (a compare the file's tests all read) is built once,
not once per worker; a file with more than one expensive fixture names a group per fixture
(`pytest.mark.xdist_group`) so its halves can run on both cores. Tests marked `serial` (signals
to process groups, wall-clock bounds) run alone, in a second pass without xdist.
"""

from __future__ import annotations

from pathlib import Path

import pytest
from hypothesis import HealthCheck, settings

from tests.helpers import FAULTY
from tests.helpers.shared_build import built_once

settings.register_profile(
    "ci",
    derandomize=True,
    database=None,
    deadline=None,
    print_blob=True,
    suppress_health_check=[HealthCheck.too_slow],
)
settings.register_profile(
    "explore",
    derandomize=False,
    deadline=None,
    max_examples=200,
    suppress_health_check=[HealthCheck.too_slow],
)
settings.load_profile("ci")


def pytest_collection_modifyitems(items: list[pytest.Item]) -> None:
    """Every test without an explicit `xdist_group` is grouped by its file. The readers of the
    one quick compare are not grouped together: the compare is built once for the whole run
    (`tests/helpers/shared_build.py`) and both workers read it."""
    for item in items:
        if item.get_closest_marker("xdist_group") is None:
            item.add_marker(pytest.mark.xdist_group(item.nodeid.split("::", 1)[0]))


def build_quick(out: Path) -> None:
    """A full `compare --quick` into `out`, with the HTML-injection drop-in."""
    from workbench.cli.main import main

    rc = main(
        ["compare", "--quick", "--out", str(out / "reports"), "--jobs", "2"]
        + ["--controller", f"{FAULTY}:ScriptError"]
    )
    assert rc == 1  # every run of the ScriptError drop-in fails: the exit status says so


@pytest.fixture(scope="session")
def quick(tmp_path_factory) -> Path:
    """One full `compare --quick` (2 seeds, 10-s runs) for the whole test run, built once over
    all xdist workers, with a drop-in whose error message is an HTML injection attempt.
    Read-only: a test that changes a report works on a copy."""
    return built_once(tmp_path_factory, "quick", build_quick) / "reports"


@pytest.fixture
def short_toml(tmp_path: Path) -> Path:
    """A 1-s paper-case1 scenario file (steady window from 0.5 s): a run in well under a
    second."""
    path = tmp_path / "short.toml"
    path.write_text('base = "paper-case1"\nduration = 1.0\nsteady_start = 0.5\n')
    return path
