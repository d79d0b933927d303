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
    assert len(a) == 2 * 2 * 5 * 20 and set(a["status"]) == {"ok"}
    assert "rms_steady_x" in a.columns and "effort" in a.columns
    pd.testing.assert_frame_equal(a, b, check_exact=True)
