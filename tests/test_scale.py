"""A big study gives the same rows on every executor: local processes and a Dask cluster
(a scheduler and two workers here) write identical runs, every accuracy column bit for bit.
(The 100,000-run version is a figure of `make bench`, section `scale`.)"""

from __future__ import annotations

from pathlib import Path

import pandas as pd
import pytest

from workbench.cli.main import main
from workbench.study.store import ResultStore

TIMING = ("wall_s", "step_us", "compute", "solver_time")

STUDY = """title = "Executors: a sweep of two scenarios and two batched laws"
seeds = 20

[[scenario]]
label = "case 1"
base = "paper-case1"
duration = 1.0
steady_start = 0.5

[[scenario]]
label = "case 2"
base = "paper-case2"
duration = 1.0
steady_start = 0.5

[[controller]]
label = "TDC"
name = "tdc"

[[controller]]
label = "KF-TDE"
name = "kf_tde"

[[sweep]]
field = "drag_scale"
values = [0.5, 0.8, 1.0, 1.5, 2.0]
"""


def _runs(out: Path) -> pd.DataFrame:
    frame = ResultStore(out).read_runs_table()
    keep = [c for c in frame.columns if not any(t in c for t in TIMING)]
    return frame[sorted(keep)].sort_values("run_id").reset_index(drop=True)


@pytest.mark.serial  # a Dask cluster of its own, with its connection timeouts
def test_a_study_on_dask_gives_the_rows_of_local_processes(tmp_path: Path) -> None:
    from distributed import LocalCluster

    path = tmp_path / "executors.toml"
    path.write_text(STUDY)
    local, dask = tmp_path / "local", tmp_path / "dask"
    argv = ["study", str(path), "--no-timing"]
    assert main([*argv, "--jobs", "2", "--out", str(local)]) == 0
    with LocalCluster(
        processes=False, n_workers=2, threads_per_worker=1, dashboard_address=":0"
    ) as cluster:
        rc = main([*argv, "--out", str(dask), "--executor", "dask"]
                  + ["--scheduler", cluster.scheduler_address])  # fmt: skip
    assert rc == 0
    a, b = _runs(local), _runs(dask)
    ours = a[a["controller"] != "zero_force"]  # the hidden reference runs its first 5 seeds
    assert len(ours) == 2 * 2 * 5 * 20 and set(a["status"]) == {"ok"}
    assert len(a) - len(ours) == 2 * 5 * 5  # once per scenario and sweep point
    assert "rms_steady_x" in a.columns and "effort" in a.columns
    pd.testing.assert_frame_equal(a, b, check_exact=True)


def test_the_csv_export_written_in_pieces_is_the_whole_tables_csv(tmp_path: Path) -> None:
    """runs.csv is written a few thousand rows at a time (its memory does not grow with the
    runs); the pieces together are the CSV of the whole table, byte for byte, whatever the
    piece size: failed rows (empty metrics, integers with holes), an extra column only some
    runs have, flags."""
    import sqlite3

    from workbench.sim.registry import ControllerSpec
    from workbench.sim.scenario import builtin_scenario
    from workbench.study.results import run_id
    from workbench.study.store.export import csv_chunks, frame
    from workbench.study.tasks import RunTask, run_task

    sc = builtin_scenario("paper-case1").with_(duration=1.0, steady_start=0.5)
    specs = [ControllerSpec("tdc"), ControllerSpec("mpc"), ControllerSpec("tdc", {"nope": 1})]
    tasks = [
        RunTask(run_id(sc.digest(), s.key(), seed, "v"), sc, s, seed, seed == 0, ())
        for s in specs
        for seed in range(2)
    ]
    results = [run_task(t) for t in tasks]
    for r in results:
        r["row"]["code_version"] = "v"
    assert {r["row"]["status"] for r in results} == {"ok", "failed"}
    store = ResultStore(tmp_path / "out")
    store.save_results(results)
    store.write_report([r["row"] for r in results], {"experiments": []})
    written = (tmp_path / "out" / "data" / "runs.csv").read_bytes()
    db = sqlite3.connect(tmp_path / "out" / "data" / "results.sqlite")
    whole = frame(db).to_csv(index=False).encode()
    assert "info_solves" in frame(db).columns  # the MPC's extra column, empty for TDC
    assert written == whole
    for chunk in (1, 2, 4, 100):
        assert b"".join(csv_chunks(db, chunk=chunk)) == whole, chunk
    db.close()
