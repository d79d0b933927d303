"""Shared test settings.

Hypothesis profiles: `ci` (the default, used by `make test` and `.ci/run`) derandomizes every
property test and keeps no example database, so the suite draws the same examples on every
machine and every run; `explore` (`make test-explore`) draws new random examples each time, to
look for new failures by hand. Pick one with `--hypothesis-profile NAME`.

Fixtures used by several test files live here; helpers imported by name in `tests/helpers/`.

Parallel runs (`make test`: pytest-xdist, `-n 2 --dist loadgroup --no-loadscope-reorder`): the
tests of one file run in one worker, so a module-scoped fixture (a compare the file's tests all
read) is built once, not once per worker; a file with more than one expensive fixture names a
group per fixture (`pytest.mark.xdist_group`) so its halves can run on both cores; the session's
quick compare is built once for both workers; the long groups start first (`START_FIRST`).
Tests marked `serial` (signals to process groups, wall-clock bounds) run alone, in a second pass
without xdist.
"""

from __future__ import annotations

import os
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


# Under xdist (`make test` passes --no-loadscope-reorder), groups start in this order: the
# builder of the quick compare first, then the groups with the longest builds, so no long group
# is left to run alone at the end; the quick compare's other readers start last, when it is
# built. Every other group keeps the collection order, in between.
START_FIRST = (
    "tests/test_compare.py",
    "tests/test_bench.py",
    "example-benchmark",
    "tests/test_results_db_processes.py",
    "tests/test_failing_controllers.py",
    "tests/test_recipe_metric.py",
    "tests/test_registry.py",
    "tests/test_recipe_estimator.py",
    "tests/test_search_examples.py",
    "tests/test_report_layout.py",
    "example-helix_current",
    "tests/test_split_batch.py",
    "tests/test_solver_time.py",
    "example-sampling_time",
    "example-drag_uncertainty",
)
START_LAST = ("tests/test_beyond_verdict.py",)


def group_of(item: pytest.Item) -> str:
    """The group name xdist gives the item (its marks' names, joined)."""
    return "_".join(sorted({str(m.args[0]) for m in item.iter_markers("xdist_group")}))


def start_rank(group: str) -> int:
    if group in START_FIRST:
        return START_FIRST.index(group)
    return len(START_FIRST) + (1 if group in START_LAST else 0)


@pytest.hookimpl(trylast=True)  # after pytest's own reordering by fixture
def pytest_collection_modifyitems(items: list[pytest.Item]) -> None:
    """Every test without an explicit `xdist_group` is grouped by its file. The readers of the
    one quick compare are not grouped together: the compare is built once for the whole run
    (`tests/helpers/shared_build.py`) and both workers read it. In an xdist worker the groups
    are put in their starting order (`START_FIRST`), each group's tests kept in order."""
    for item in items:
        if item.get_closest_marker("xdist_group") is None:
            item.add_marker(pytest.mark.xdist_group(item.nodeid.split("::", 1)[0]))
    if os.environ.get("PYTEST_XDIST_WORKER"):
        items.sort(key=lambda item: start_rank(group_of(item)))  # stable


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
