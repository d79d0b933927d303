"""In a study, seeds run as batch tasks: grouped by run length and plant, and their rows equal
the rows of the per-seed tasks (timing columns aside), in the engine and through `compare`."""

from __future__ import annotations

import numpy as np

from tests.helpers.batch_cases import drifting, short
from workbench.sim.registry import ControllerSpec
from workbench.sim.scenario import builtin_scenario

TIMING = ("step_us", "run_compute_s", "wall_s", "batched", "info_solver_time")


def _tasks(seeds, spec, scenario, traced_first=True, budget=None):
    from workbench.study.results import run_id
    from workbench.study.tasks import RunTask

    return [
        RunTask(
            run_id(scenario.digest(), spec.key(), s, "v"),
            scenario,
            spec,
            s,
            traced_first and i == 0,
            (),
            budget,
        )
        for i, s in enumerate(seeds)
    ]


def test_a_sweep_of_plant_scalings_is_one_batch_task_and_other_changes_are_not():
    from workbench.study.batch_tasks import BatchTask, group_tasks

    base = short("paper-case1")
    spec = ControllerSpec("tdc")
    swept = [base.with_(name=f"drag x{x}", drag_scale=x) for x in (0.5, 1.0, 2.0)]
    tasks = [t for sc in swept for t in _tasks(range(2), spec, sc, traced_first=False)]
    tasks += _tasks(range(2), spec, short("paper-case2"), traced_first=False)
    units = group_tasks(tasks)
    assert [len(u.tasks) for u in units if isinstance(u, BatchTask)] == [6, 2]
    assert {t.scenario.name for t in units[0].tasks} == {s.name for s in swept}


def test_batch_task_rows_equal_run_task_rows():
    from workbench.study.batch_tasks import BatchTask, group_tasks, run_unit
    from workbench.study.tasks import run_task

    scenario = drifting(4.0)  # some seeds diverge: their rows too
    tdc, lin = ControllerSpec("kf_tde", {}, "KF-TDE"), ControllerSpec("linear")
    mpc_like = ControllerSpec("mpc")  # no batch version
    tasks = (
        _tasks(range(5), lin, scenario)
        + _tasks(range(3), tdc, scenario)
        + _tasks(range(2), mpc_like, scenario, traced_first=False)
        + _tasks([7], tdc, scenario, traced_first=False)
    )
    units = group_tasks(tasks, max_batch=4)
    kinds = [(type(u).__name__, len(u.tasks) if isinstance(u, BatchTask) else 1) for u in units]
    # linear: 3 + 2 (at most 4, evenly), KF-TDE: 3 seeds + seed 7 (one group), the MPC: per seed
    assert kinds == [
        ("BatchTask", 3),
        ("BatchTask", 2),
        ("BatchTask", 4),
        ("RunTask", 1),
        ("RunTask", 1),
    ]
    got = [r for u in units for r in run_unit(u)]
    order = [t for u in units for t in (u.tasks if isinstance(u, BatchTask) else (u,))]
    assert sorted(t.run_id for t in order) == sorted(t.run_id for t in tasks)
    statuses = set()
    for task, result in zip(order, got, strict=True):
        want = run_task(task)
        a, b = result["row"], want["row"]
        assert set(a) == set(b)
        for key in a:
            if not key.startswith(TIMING):
                assert a[key] == b[key] or (a[key] != a[key] and b[key] != b[key]), key
        statuses.add(a["status"])
        assert (result["trace"] is None) == (want["trace"] is None)
        if want["trace"] is not None:
            for key in ("t", "eta", "eta_r", "eta_hat", "tau", "status", "fail_time"):
                np.testing.assert_array_equal(result["trace"][key], want["trace"][key], key)
    assert statuses == {"ok", "diverged"}


def test_compare_with_and_without_batches_gives_the_same_runs(tmp_path):
    import pandas as pd

    from workbench.cli.main import main

    small = ["--quick", "--seeds", "3", "--only", "fig4", "--jobs", "1"]
    assert main(["compare", *small, "--out", str(tmp_path / "a")]) == 0
    assert main(["compare", *small, "--no-batch", "--out", str(tmp_path / "b")]) == 0
    a = pd.read_csv(tmp_path / "a" / "data" / "runs.csv")
    b = pd.read_csv(tmp_path / "b" / "data" / "runs.csv")
    assert a["batched"].all() and not b["batched"].any()
    keep = sorted(c for c in a.columns if not c.startswith(TIMING))
    pd.testing.assert_frame_equal(a[keep], b[keep])


def test_short_runs_batch_more_seeds_at_the_same_log_size():
    from workbench.study.batch_tasks import (
        BATCH_SEED_STEPS,
        MAX_BATCH,
        batch_seeds,
        group_tasks,
    )

    assert batch_seeds(10_000) == BATCH_SEED_STEPS // 10_000  # a 100-s run at T = 0.01 s
    assert batch_seeds(500) == min(MAX_BATCH, BATCH_SEED_STEPS // 500)
    assert batch_seeds(10) == MAX_BATCH and batch_seeds(10**9) == 1
    scenario = builtin_scenario("paper-case1").with_(duration=0.5, steady_start=0.25)
    spec = ControllerSpec("tdc")
    tasks = _tasks(range(MAX_BATCH + 3), spec, scenario, traced_first=False)
    units = group_tasks(tasks)  # two batches, as even as they can be
    assert [len(u.tasks) for u in units] == [MAX_BATCH // 2 + 2, MAX_BATCH // 2 + 1]
    assert [t.seed for u in units for t in u.tasks] == list(range(MAX_BATCH + 3))
