"""A large batch split across processes: each seed keeps its own streams, so the rows of a
batch run as parts on two worker processes equal the rows of the whole batch in one process,
bit for bit; and the EnKF-TDE's fast path split so still equals the reference path."""

from __future__ import annotations

import math

import numpy as np

from workbench.sim.metrics import run_metrics
from workbench.sim.registry import ControllerSpec, make_controller
from workbench.sim.runner import run
from workbench.sim.scenario import builtin_scenario
from workbench.study.batch_tasks import BatchTask, group_tasks, run_unit, split_evenly
from workbench.study.executor import make_executor
from workbench.study.results import run_id
from workbench.study.tasks import RunTask

TIMING = ("wall_s", "step_us", "compute")
SEEDS = range(8)


def _tasks(spec: ControllerSpec, scenario) -> list[RunTask]:
    return [
        RunTask(run_id(scenario.digest(), spec.key(), s, "v"), scenario, spec, s, False, ())
        for s in SEEDS
    ]


def _accuracy(row: dict) -> dict:
    return {k: v for k, v in row.items() if not any(t in k for t in TIMING)}


def _split(groups: list[list[RunTask]], max_batch: int) -> list[list[dict]]:
    """Each group's rows, its batch run in parts of at most `max_batch` seeds on a pool of two
    worker processes (one pool for every group: a pool costs seconds to start)."""
    units = [group_tasks(tasks, max_batch=max_batch) for tasks in groups]
    flat = [u for us in units for u in us]
    got = dict(make_executor("local", 2, None).imap(run_unit, flat))
    rows, i = [], 0
    for us in units:
        rows.append([r["row"] for j in range(i, i + len(us)) for r in got[j]])
        i += len(us)
    return rows


def test_a_batch_split_across_two_processes_equals_it_in_one_process() -> None:
    scenario = builtin_scenario("paper-case1").with_(duration=2.0, steady_start=1.0)
    groups = [
        _tasks(spec, scenario) for spec in (ControllerSpec("enkf_tde"), ControllerSpec("tdc"))
    ]
    assert [len(u.tasks) for u in group_tasks(groups[0], max_batch=3)] == [3, 3, 2]
    for tasks, split in zip(groups, _split(groups, 3), strict=True):
        whole = run_unit(BatchTask(tuple(tasks)))  # one batch, this process
        assert [r["seed"] for r in split] == list(SEEDS)
        for a, b in zip(split, whole, strict=True):
            x, y = _accuracy(a), _accuracy(b["row"])
            assert x.keys() == y.keys()
            for k in x:  # bit for bit (NaN where both are NaN)
                assert x[k] == y[k] or (x[k] != x[k] and y[k] != y[k]), (tasks[0].spec.name, k)


def test_the_fast_enkf_split_across_processes_equals_the_reference_path() -> None:
    spec = ControllerSpec("enkf_tde")
    reference = ControllerSpec("enkf_tde", {"implementation": "reference"})
    cases = ("paper-case1", "paper-case2", "paper-case3", "noise-free")
    scenarios = [builtin_scenario(c).with_(duration=2.0, steady_start=1.0) for c in cases]
    for scenario, split in zip(scenarios, _split([_tasks(spec, s) for s in scenarios], 4),
                               strict=True):  # fmt: skip
        for row in split:
            want = run_metrics(run(scenario, make_controller(reference), row["seed"]))
            for key in ("rms_whole_x", "rms_whole_y", "rms_whole_z", "max_err_x", "effort"):
                assert math.isclose(row[key], want[key], rel_tol=0, abs_tol=1e-9), (
                    scenario.name, key)  # fmt: skip


def test_parts_are_even_and_keep_the_order() -> None:
    items = list(range(10))
    assert [len(p) for p in split_evenly(items, 3)] == [4, 3, 3]
    assert [x for p in split_evenly(items, 3) for x in p] == items
    assert split_evenly(items, 20) == [(i,) for i in items]
    assert split_evenly(items, 0) == [tuple(items)]
    assert np.array_equal(np.concatenate(split_evenly(items, 4)), items)
