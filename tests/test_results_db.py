"""The results database of an output directory (data/results.sqlite): the same rows as the
per-run JSON files it replaces, bit for bit; runs.csv as its export; the schema refusing rows
that break it, by column; the old layout converted once; the report, `query` and
`load_results` reading it."""

from __future__ import annotations

import json
import math
import shutil
import sqlite3
import struct
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

import workbench
from workbench.cli.main import main
from workbench.study.api import execute_study, runs_frame
from workbench.study.results import ResultStore, SchemaError, StoreError
from workbench.study.settings import run_settings
from workbench.study.store import schema
from workbench.study.studyfile import MAX_SEEDS
from workbench.study.studyfile_expand import REFERENCE

HERE = Path(__file__).resolve().parent
OLD = HERE / "data" / "old_format"  # written by the per-run JSON layout (1 cell, 2 seeds)
OLD_ROWS = {p.stem: json.loads(p.read_text()) for p in (OLD / "data" / "runs").glob("*.json")}
NOT_ACCURACY = {"code_version", "run_id"}  # a new code version names its runs anew


def settings(out, **changes):
    """The settings `study --jobs 1 --no-timing` gives, into `out`."""
    return run_settings(out=out, seeds_max=MAX_SEEDS, jobs=1, timing_reps=None, **changes)


def bits(value):
    """A value with floats compared bit for bit (NaN as stored: None)."""
    if isinstance(value, float):
        return None if math.isnan(value) else struct.pack("<d", value)
    return value


def run_cli(argv: list[str], capsys) -> tuple[int, str, str]:
    rc = main(argv)
    out, err = capsys.readouterr()
    return rc, out, err


@pytest.fixture
def old_copy(tmp_path: Path) -> Path:
    out = tmp_path / "old"
    shutil.copytree(OLD, out)
    return out


@pytest.fixture(scope="module")
def fresh(tmp_path_factory) -> Path:
    """The fixture's study run again by this code (quick, 2 seeds, batched as before)."""
    out = tmp_path_factory.mktemp("fresh") / "out"
    execute_study(OLD / "study.toml", settings(out, quick=True))
    return out


def test_a_fresh_study_stores_the_rows_the_json_layout_stored_bit_for_bit(fresh: Path) -> None:
    store = ResultStore(fresh, readonly=True)
    stored = store.read_all_runs()
    stored = stored[stored["controller"] != REFERENCE]  # beside them, the hidden reference's
    assert len(stored) == len(OLD_ROWS) == 2
    rows = store.load_rows(stored["run_id"])
    by_key = {(r["scenario_digest"], r["spec_key"], r["seed"]): r for r in rows.values()}
    for old in OLD_ROWS.values():
        new = by_key[(old["scenario_digest"], old["spec_key"], old["seed"])]
        for key, value in old.items():
            if key not in NOT_ACCURACY:
                assert bits(new[key]) == bits(value), key
                assert type(new[key]) is type(value), key


def test_the_old_layout_is_converted_once_with_every_value(old_copy: Path) -> None:
    store = ResultStore(old_copy)
    notice = store.upgrade()
    assert notice is not None and "2 runs" in notice and "1 traces" in notice
    assert store.upgrade() is None  # once
    data = old_copy / "data"
    assert sorted(p.name for p in data.iterdir() if not p.name.startswith("results.sqlite")) == [
        "runs.csv"
    ]
    rows = store.load_rows(OLD_ROWS)
    assert set(rows) == set(OLD_ROWS)
    for rid, old in OLD_ROWS.items():
        assert {k: bits(v) for k, v in old.items()} == {
            k: bits(v) for k, v in rows[rid].items() if k in old
        }
        assert all(rows[rid][k] is None for k in rows[rid].keys() - old.keys())
    manifest = json.loads((OLD / "data" / "manifest.json").read_text())
    assert store.read_manifest() == manifest
    assert store.read_timing() == json.loads((OLD / "data" / "timing.json").read_text())
    rid = manifest["experiments"][0]["cells"][0]["trace_run_id"]
    old_trace = json.loads((OLD / "data" / "traces" / f"{rid}.json").read_text())
    trace = store.load_trace(rid)
    assert list(trace) == list(old_trace)
    for key, value in old_trace.items():
        if isinstance(value, list):
            expected = np.asarray(value, float)
            assert trace[key].shape == expected.shape and np.array_equal(trace[key], expected)
        else:
            assert trace[key] == value


def test_the_report_converts_an_old_directory_and_renders_the_same_table(
    old_copy: Path, capsys
) -> None:
    rc, out, err = run_cli(["report", "--out", str(old_copy)], capsys)
    assert rc == 0 and "converted" in err and "results.sqlite" in err
    summary = pd.read_csv(old_copy / "tables" / "study_summary.csv")
    before = pd.read_csv(OLD / "tables" / "study_summary.csv")  # the old code's
    # the same numbers, bit for bit, but for the intervals: the old code's were linear, now an
    # RMS's interval is on the log scale (`intervals.mean_interval`, the compare's)
    kept = [c for c in before.columns if not c.endswith(("_lo", "_hi"))]
    pd.testing.assert_frame_equal(summary[kept], before[kept], check_exact=True)
    assert (summary[[c for c in summary.columns if c.endswith("_lo")]] > 0).all().all()
    rc, out, err = run_cli(["report", "--out", str(old_copy)], capsys)
    assert rc == 0 and "converted" not in err


def test_runs_csv_is_the_report_table_of_the_database(fresh: Path) -> None:
    csv = pd.read_csv(fresh / "data" / "runs.csv")
    db = sqlite3.connect(fresh / "data" / "results.sqlite")
    sql = pd.read_sql_query("SELECT * FROM report", db)
    db.close()
    # the study's 2 runs and the 2 of its hidden zero-force reference
    assert list(csv["run_id"]) == list(sql["run_id"]) and len(csv) == 2 + 2
    for col in csv.columns:
        assert [_cell(col, v) for v in csv[col]] == [_cell(col, v) for v in sql[col]], col
    left_out = set(sql.columns) - set(csv.columns)  # only empty columns are left out
    assert all(sql[c].isna().all() for c in left_out), left_out


def _cell(column: str, value):
    """A table value as CSV can hold it: empty for NULL (and for empty text), flags as bools,
    numbers bit for bit as floats."""
    if value is None or value == "" or (isinstance(value, float) and math.isnan(value)):
        return None
    if column in schema.FLAGS:
        return bool(value)
    if isinstance(value, (int, float, np.number)):
        return bits(float(value))
    return value


def test_load_results_is_what_run_study_returned(fresh: Path) -> None:
    loaded = workbench.load_results(fresh)
    assert set(loaded["experiment"]) == {"study_study"}
    store = ResultStore(fresh, readonly=True)
    manifest = store.read_manifest()
    assert list(loaded["run_id"]) == manifest["experiments"][0]["cells"][0]["run_ids"]
    assert (loaded["study"] == "study").all() and (loaded["controller"] == "TDC").all()
    stored = store.load_rows(loaded["run_id"])
    for _, row in loaded.iterrows():
        assert bits(row["rms_steady_z"]) == bits(stored[row["run_id"]]["rms_steady_z"])
    with pytest.raises(StoreError, match="results.sqlite"):
        workbench.load_results(fresh.parent / "nothing here")


def test_load_results_equals_the_frame_of_the_run(tmp_path: Path) -> None:
    run = execute_study(OLD / "study.toml", settings(tmp_path, quick=True))
    mine = workbench.load_results(tmp_path).drop(columns="experiment")
    theirs = runs_frame(run)
    # the core columns in the run's order; an extra column (a metric beyond the core, such as
    # overshoot_z) is stored only where it has a value, so one that is NaN in every run is absent
    labels = list(theirs.columns[: list(theirs.columns).index("seed") + 1])
    assert list(mine.columns[: len(labels)]) == labels
    core = [c for c in theirs.columns if c in schema.CORE_NAMES]
    assert [c for c in mine.columns if c in schema.CORE_NAMES] == core
    assert set(mine.columns) <= set(theirs.columns)
    assert all(theirs[c].isna().all() for c in set(theirs.columns) - set(mine.columns))
    for col in mine.columns:
        assert [bits(v) for v in mine[col]] == [bits(v) for v in theirs[col]], col


# --- the schema ------------------------------------------------------------------------------


def _row(rid: str = "r1", **changes) -> dict:
    row = dict(next(iter(OLD_ROWS.values())))
    row.update({"run_id": rid, **changes})
    return row


@pytest.mark.parametrize(
    ("column", "value"),
    [
        ("rms_whole_x", -1.0),
        ("rms_steady_z", -1e-300),
        ("effort", -3.0),
        ("max_err_y", "far"),
        ("saturation", 1.5),
        ("status", "weird"),
        ("status", None),
        ("seed", -1),
        ("seed", 2**63),
        ("scenario", None),
        ("used_oracle", 2),
        ("n_steps", 1.5),
        ("run_id", ""),
    ],
)
def test_a_row_breaking_the_schema_is_refused_naming_the_column(
    tmp_path: Path, column: str, value
) -> None:
    store = ResultStore(tmp_path)
    good, bad = _row("good"), _row("bad", **{column: value})
    with pytest.raises(SchemaError, match=rf"\b{column}\b") as info:
        store.save_results([{"row": good, "trace": None}, {"row": bad, "trace": None}])
    assert len(str(info.value).splitlines()) == 1
    assert store.count() == 0  # nothing of the batch
    store.save_results([{"row": good, "trace": None}])
    assert store.count() == 1


def test_a_new_key_becomes_a_column_and_reads_back_as_written(tmp_path: Path) -> None:
    store = ResultStore(tmp_path)
    rows = [
        _row("a", info_solves=12.0, info_converged=True, info_where=[1, 2]),
        _row("b", info_solves=3.5),
    ]
    store.save_results([{"row": r, "trace": None} for r in rows])
    back = store.load_rows(["a", "b"])
    assert back["a"]["info_solves"] == 12.0 and back["a"]["info_converged"] is True
    assert back["a"]["info_where"] == [1, 2]
    assert "info_converged" not in back["b"]  # a key the row did not have
    with pytest.raises(SchemaError, match="info_converged"):
        store.save_results([{"row": _row("c", info_converged=0.5), "trace": None}])
    with pytest.raises(SchemaError, match="INFO_SOLVES"):
        store.save_results([{"row": _row("d", INFO_SOLVES=1.0), "trace": None}])


def test_a_database_made_before_a_core_column_is_read_and_written(tmp_path: Path) -> None:
    """A core column added to the schema later (max_err_steady_x) is NULL for the older rows,
    read-only or not, and a new row stores it."""
    store = ResultStore(tmp_path)
    store.write_report([_row("old")], {"experiments": []})
    store.close()
    db = sqlite3.connect(tmp_path / "data" / "results.sqlite")
    db.execute("DROP VIEW report")
    db.execute('ALTER TABLE runs DROP COLUMN "max_err_steady_x"')  # as before the column
    db.execute(schema.TABLES[-1])  # the view again
    db.commit()
    db.close()
    ro = ResultStore(tmp_path, readonly=True)
    frame = ro.read_runs_table()
    assert list(frame["run_id"]) == ["old"] and frame["max_err_steady_x"].isna().all()
    assert ro.validate() == {"experiments": []}  # `report` checks it before rendering
    ro.close()
    store = ResultStore(tmp_path)
    store.save_results([{"row": _row("new", max_err_steady_x=0.25), "trace": None}])
    assert store.load_rows(["new"])["new"]["max_err_steady_x"] == 0.25
    assert store.load_rows(["old"])["old"].get("max_err_steady_x") is None


def test_resume_reads_the_cache_in_one_query(fresh: Path, monkeypatch) -> None:
    calls = []
    for name in ("load_rows", "load_columns", "traced", "load_trace", "read_all_runs"):
        original = getattr(ResultStore, name)

        def spy(self, *args, _name=name, _original=original, **kwargs):
            calls.append(_name)
            return _original(self, *args, **kwargs)

        monkeypatch.setattr(ResultStore, name, spy)
    run = execute_study(OLD / "study.toml", settings(fresh, quick=True, resume=True))
    assert run.outcome.reused == 2 + 2  # and the hidden zero-force reference's
    assert sorted(calls) == ["load_columns", "traced"]
    # the reused rows, read by column, are the rows `load_rows` reads: keys, types and bits
    ids = [t.run_id for t in run.outcome.tasks]
    with ResultStore(fresh) as store:
        stored = store.load_rows(ids)
    for rid in ids:
        mine = run.outcome.rows[rid]
        assert list(mine) == list(stored[rid]), rid
        assert {k: (type(v), bits(v)) for k, v in mine.items()} == {
            k: (type(v), bits(v)) for k, v in stored[rid].items()
        }, rid


def test_rows_by_column_are_the_rows_load_rows_reads(tmp_path: Path) -> None:
    from workbench.study.store.sql import ABSENT

    store = ResultStore(tmp_path)
    rows = [
        _row("a", info_solves=12.0, info_converged=True, info_where=[1, 2]),
        _row("b", info_solves=3.5),
        _row("c", info_only_c="text"),
    ]
    store.save_results([{"row": r, "trace": None} for r in rows])
    ids, columns = store.load_columns(["b", "a", "zz"])
    by_row = store.load_rows(["a", "b"])
    assert sorted(ids) == ["a", "b"] and "info_only_c" not in columns  # no selected row has it
    for k, rid in enumerate(ids):
        rebuilt = {n: c[k] for n, c in columns.items() if c[k] is not ABSENT}
        assert rebuilt == by_row[rid] and list(rebuilt) == list(by_row[rid])
    assert columns["info_converged"][ids.index("b")] is ABSENT


# --- damaged data ----------------------------------------------------------------------------


def test_a_damaged_database_is_one_line(tmp_path: Path, fresh: Path, capsys) -> None:
    out = tmp_path / "r"
    shutil.copytree(fresh, out)
    db = sqlite3.connect(out / "data" / "results.sqlite")
    db.execute("PRAGMA ignore_check_constraints = ON")
    db.execute("UPDATE runs SET rms_whole_y = -2.0")
    db.commit()
    db.close()
    rc, _, err = run_cli(["report", "--out", str(out)], capsys)
    assert rc == 2 and "rms_whole_y" in err and len(err.strip().splitlines()) == 1
    (out / "data" / "results.sqlite").write_bytes(b"not a database at all" * 100)
    for suffix in ("-wal", "-shm"):
        (out / "data" / f"results.sqlite{suffix}").unlink(missing_ok=True)
    rc, _, err = run_cli(["report", "--out", str(out)], capsys)
    assert rc == 2 and "results.sqlite" in err and len(err.strip().splitlines()) == 1
    rc, _, err = run_cli(["report", "--out", str(tmp_path / "empty")], capsys)
    assert rc == 2 and "results.sqlite" in err


# --- query -----------------------------------------------------------------------------------


def test_query_prints_a_small_table(fresh: Path, capsys) -> None:
    sql = (
        "SELECT label, count(*) AS n, max(rms_steady_x) > 0 AS pos FROM report "
        f"WHERE controller != '{REFERENCE}' GROUP BY label"
    )
    rc, out, _ = run_cli(["query", str(fresh), sql], capsys)
    lines = out.splitlines()
    assert rc == 0 and lines[0].split() == ["label", "n", "pos"]
    assert lines[2].split() == ["TDC", "2", "1"] and lines[-1] == "(1 rows)"
    rc, out, _ = run_cli(["query", str(fresh), "SELECT seed FROM runs", "--max-rows", "1"], capsys)
    assert rc == 0 and "more not shown" in out


@pytest.mark.parametrize(
    "sql",
    [
        "DELETE FROM runs",
        "UPDATE runs SET seed = 1",
        "INSERT INTO meta VALUES ('x', 'y')",
        "DROP TABLE runs",
        "ATTACH DATABASE 'elsewhere.sqlite' AS other",
        "PRAGMA journal_mode = DELETE",
        "CREATE TABLE x (a)",
        "SELECT 1; DELETE FROM runs",
        "SELEC 1",
    ],
)
def test_query_runs_nothing_but_a_read(fresh: Path, sql: str, capsys) -> None:
    before = ResultStore(fresh, readonly=True).count()
    rc, out, err = run_cli(["query", str(fresh), sql], capsys)
    assert rc == 2 and out == "" and err.startswith("error: query:")
    assert len(err.strip().splitlines()) == 1
    assert ResultStore(fresh, readonly=True).count() == before
    assert not (Path.cwd() / "elsewhere.sqlite").exists()


# --- exports ---------------------------------------------------------------------------------


def test_parquet_is_written_only_with_pyarrow(fresh: Path) -> None:
    parquet = fresh / "data" / "runs.parquet"
    try:
        import pyarrow  # noqa: F401
    except ImportError:
        assert not parquet.exists()
        return
    frame = pd.read_parquet(parquet)
    csv = pd.read_csv(fresh / "data" / "runs.csv")
    assert list(frame.columns) == list(csv.columns)
    assert frame["rms_steady_x"].tolist() == csv["rms_steady_x"].tolist()


def test_a_converted_report_still_names_its_owner(old_copy: Path, capsys) -> None:
    """Converted by `report` (no writer claimed it): the owner comes from the database's
    manifest, so no other report replaces it without --force."""
    from workbench.study.outdir import OutputOwned, Owner, check_claim, read_owner

    assert main(["report", "--out", str(old_copy)]) == 0
    assert not (old_copy / "data" / "manifest.json").exists()
    owner = read_owner(old_copy)
    assert owner is not None and owner.kind == "study"
    with pytest.raises(OutputOwned, match="holds the study"):
        check_claim(old_copy, Owner("compare"), force=False)
