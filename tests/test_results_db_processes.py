"""The results database under several processes: a writer killed inside a transaction leaves
nothing of its batch and a resume completes with the same rows; two writers at once lose and
duplicate nothing, and a reader never sees half a batch; a 2,000-run study (20,000 in
`make test-slow`) leaves a handful of files (no file per run)."""

from __future__ import annotations

import os
import subprocess
import sys
import time
from pathlib import Path

import pytest

from workbench.study.api import execute_study
from workbench.study.results import ResultStore
from workbench.study.settings import run_settings
from workbench.study.studyfile import MAX_SEEDS, StudyError, parse_seeds
from workbench.study.studyfile_expand import REFERENCE_SEEDS

ROOT = Path(__file__).resolve().parents[1]
ENV = {**os.environ, "PYTHONPATH": str(ROOT)}

# three cells of three seeds: three units (batches) of three runs, each its own transaction
STUDY = """
title = "three batches"
seeds = 3

[[scenario]]
label = "a"
base = "paper-case1"
duration = 0.5
steady_start = 0.2
T = 0.05

[[scenario]]
label = "b"
base = "paper-case1"
duration = 0.6
steady_start = 0.2
T = 0.05

[[scenario]]
label = "c"
base = "paper-case1"
duration = 0.7
steady_start = 0.2
T = 0.05

[[controller]]
label = "TDC"
name = "tdc"
"""

# dies (os._exit, no clean-up at all) inside the transaction of the second unit's results,
# after its rows are inserted and before the commit
DIE_IN_SECOND_BATCH = """
import os, sys
from workbench.study.store import sql
from workbench.study.api import execute_study
save, calls = sql.save, []
def dying(db, rows, traces):
    save(db, rows, traces)
    calls.append(len(rows))
    if len(calls) == 2:
        os._exit(3)
sql.save = dying
from workbench.study.settings import run_settings
from workbench.study.studyfile import MAX_SEEDS
execute_study(sys.argv[1], run_settings(out=sys.argv[2], seeds_max=MAX_SEEDS, jobs=1,
                                        timing_reps=None))
"""


def settings(out, **changes):
    """The settings `study --jobs 1 --no-timing` gives, into `out`."""
    return run_settings(out=out, seeds_max=MAX_SEEDS, jobs=1, timing_reps=None, **changes)


def frame(out: Path):
    with ResultStore(out, readonly=True) as store:
        return store.read_all_runs().sort_values("run_id").reset_index(drop=True)


def test_a_writer_killed_in_a_transaction_leaves_no_partial_batch(tmp_path: Path) -> None:
    study = tmp_path / "three.toml"
    study.write_text(STUDY)
    out = tmp_path / "killed"
    proc = subprocess.run(
        [sys.executable, "-c", DIE_IN_SECOND_BATCH, str(study), str(out)],
        env=ENV, capture_output=True, timeout=300,
    )  # fmt: skip
    assert proc.returncode == 3, proc.stderr.decode()
    with ResultStore(out, readonly=True) as store:
        kept = store.read_all_runs()
    assert len(kept) == 3 and kept["scenario"].nunique() == 1  # the first batch, whole
    run = execute_study(study, settings(out, resume=True))
    # 9 runs of the study and 9 of its hidden zero-force reference (3 scenarios x 3 seeds)
    assert run.outcome.reused == 3 and len(run.outcome.tasks) == 9 + 9
    fresh = tmp_path / "fresh"
    execute_study(study, settings(fresh))
    a, b = frame(out), frame(fresh)
    assert len(a) == 9 + 9 and a.equals(b)
    assert (out / "data" / "runs.csv").read_bytes() == (fresh / "data" / "runs.csv").read_bytes()


WRITER = """
import sys, time
from pathlib import Path
from workbench.study.results import ResultStore
out, who, start = sys.argv[1], sys.argv[2], Path(sys.argv[3])
while not start.exists():
    time.sleep(0.001)
store = ResultStore(out)
def row(rid, seed):
    return {"run_id": rid, "scenario": "s", "scenario_digest": "d", "spec_key": who,
            "seed": seed, "status": "ok", "rms_whole_x": 0.5, "info_" + who: 1.0,
            "info_shared": float(seed)}
for b in range(60):
    own = [row(f"{who}-{b}-{i}", i) for i in range(5)]
    shared = [row(f"shared-{b}-{i}", i) for i in range(5)]  # the other writer writes these too
    store.save_results([{"row": r, "trace": None} for r in own])
    store.save_results([{"row": r, "trace": None} for r in shared])
"""


def test_two_writers_at_once_lose_and_duplicate_nothing(tmp_path: Path) -> None:
    out, start = tmp_path / "both", tmp_path / "start"
    procs = [
        subprocess.Popen(
            [sys.executable, "-c", WRITER, str(out), who, str(start)],
            env=ENV,
            stderr=subprocess.PIPE,
        )  # fmt: skip
        for who in ("a", "b")
    ]
    time.sleep(1.0)  # both imported and waiting
    start.touch()
    seen = set()
    while any(p.poll() is None for p in procs):
        if (out / "data" / "results.sqlite").exists():
            with ResultStore(out, readonly=True) as store:
                n = store.count()
            assert n % 5 == 0, n  # whole batches only
            seen.add(n)
        time.sleep(0.01)
    for p in procs:
        assert p.wait() == 0, p.stderr.read().decode()
    runs = frame(out)
    assert len(runs) == runs["run_id"].nunique() == 2 * 60 * 5 + 60 * 5
    for who in ("a", "b"):
        mine = runs[runs["run_id"].str.startswith(f"{who}-")]
        assert len(mine) == 300 and mine[f"info_{who}"].eq(1.0).all()
    assert runs["info_shared"].eq(runs["seed"].astype(float)).all()
    assert len(seen) > 1  # the reader did look while they wrote


def many_study(seeds: int) -> str:
    """Two cells of `seeds` 0.5-s TDC runs (T = 0.1 s)."""
    return f"""
title = "many short runs"
seeds = {seeds}

[[scenario]]
label = "case 1"
base = "paper-case1"
duration = 0.5
steady_start = 0.2
T = 0.1

[[scenario]]
label = "case 2"
base = "paper-case2"
duration = 0.5
steady_start = 0.2
T = 0.1

[[controller]]
label = "TDC"
name = "tdc"
"""


@pytest.mark.parametrize(
    "n",
    [
        2_000,  # by default: a file per run, or per few runs, would still be 20 times too many
        pytest.param(20_000, marks=pytest.mark.slow),  # the scale the store is built for
    ],
)
def test_a_large_study_leaves_fewer_than_100_files(tmp_path: Path, n: int) -> None:
    seeds = n // 2 - REFERENCE_SEEDS  # and the hidden zero-force reference's runs per cell
    study = tmp_path / "many.toml"
    study.write_text(many_study(seeds))
    out = tmp_path / "many"
    run = execute_study(study, settings(out))
    assert 2 * seeds + 2 * REFERENCE_SEEDS == n
    assert len(run.outcome.tasks) == n
    files = [p for p in out.rglob("*") if p.is_file()]
    assert len(files) < 100, sorted(str(p.relative_to(out)) for p in files)
    with ResultStore(out, readonly=True) as store:
        assert store.count() == n and len(store.read_runs_table()) == n


def test_a_cell_takes_up_to_100000_seeds() -> None:
    def fail(text: str) -> StudyError:
        return StudyError(text)

    assert MAX_SEEDS == 100_000
    assert len(parse_seeds(100_000, "seeds", fail)) == 100_000
    assert len(parse_seeds(list(range(100_000)), "seeds", fail)) == 100_000
    with pytest.raises(StudyError, match=r"1\.\.100000"):
        parse_seeds(100_001, "seeds", fail)
