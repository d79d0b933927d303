"""`ResultStore`: the results database of one output directory, OUT/data/results.sqlite.

What it holds (schema: workbench.study.store.schema):
  runs          one typed row per finished run, the `--resume` cache (every code version until
                pruned); `columns` lists the extra columns some controllers add
  traces        the small trace (every 0.1 s) of the runs that figures use
  report_runs   which runs the report last written from this directory shows (view `report`)
  documents     the manifest (experiments, cells, studies, settings, provenance) and the
                serial timing pass's document (workbench.study.timing), as JSON text
  meta          the schema version

Exports beside it: data/runs.csv (the report's runs, always) and data/runs.parquet (with
pyarrow). The engine writes the results of each finished unit (a batch of seeds) in one
transaction (`save_results`); resume reads every needed row in one query (`load_rows`).
An output directory in the old layout (a JSON file per run) is converted once, on first use
(`upgrade`, whose message the command line prints).
"""

from __future__ import annotations

import contextlib
import json
import math
import os
import secrets
import sqlite3
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from workbench.study.store import export, legacy, schema, sql
from workbench.study.store import traces as trace_blobs
from workbench.study.store.files import TMP_SUFFIX, is_stale_temporary

DB_NAME = "results.sqlite"


class ResultStore:
    """The data/ directory of one report: rows, traces, manifest and timing by run id.

    `readonly`: open the database with SQLite's read-only mode (no write can happen through
    this store); a missing database is then an error instead of a new, empty one."""

    def __init__(self, out_dir: str | Path, *, readonly: bool = False) -> None:
        self.out = Path(out_dir)
        self.data = self.out / "data"
        self.path = self.data / DB_NAME
        self.readonly = readonly
        self.notice: str | None = None  # what `upgrade` did, for the command line to print
        self._db: sqlite3.Connection | None = None

    # --- the connection --------------------------------------------------------------------------
    def _conn(self) -> sqlite3.Connection:
        if self._db is None:
            self.upgrade()
            if self.readonly and not self.path.is_file():
                raise sql.StoreError(
                    f"{self.path}: no results database; run `compare` or `study` first"
                )
            self._db = sql.connect(self.path, readonly=self.readonly)
        return self._db

    def close(self) -> None:
        """Close the connection (the last one to close folds the write-ahead log back into
        the database file); the store reopens on its next use."""
        if self._db is not None:
            self._db.close()
            self._db = None

    def __enter__(self) -> ResultStore:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def exists(self) -> bool:
        return self.path.is_file() or legacy.is_old_format(self.data)

    def upgrade(self) -> str | None:
        """Convert an output directory of the old layout into the database, once; returns what
        was done (None: nothing to do). The database is built beside and moved into place
        whole, so an interrupted conversion leaves the old files as they were."""
        if self.path.is_file() or not legacy.is_old_format(self.data):
            return None
        old = legacy.read_old_format(self.data)
        if not os.access(self.data, os.W_OK):
            raise sql.StoreError(
                f"{self.data}: holds results in the old layout (a JSON file per run); converting "
                "them into the database needs a writable directory"
            )
        tmp = self.data / f".{DB_NAME}.{os.getpid()}.{secrets.token_hex(4)}{TMP_SUFFIX}"
        db = sql.connect(tmp)
        try:
            with sql.transaction(db):
                sql.save(db, old.rows, old.traces)
                sql.set_report(db, old.report_ids)
                if old.manifest is not None:
                    sql.put_document(db, "manifest", _manifest_parts(old.manifest))
                if old.timing is not None:
                    sql.put_document(db, "timing", _timing_parts(old.timing))
                db.execute("INSERT INTO meta VALUES ('converted_from', 'per-run JSON files')")
            db.close()
            try:
                os.link(tmp, self.path)  # never over a database another process made first
            except FileExistsError:
                return None
        except schema.SchemaError as exc:
            raise sql.StoreError(f"{self.data}: old results damaged ({exc})") from None
        finally:
            db.close()
            for suffix in ("", "-wal", "-shm"):
                Path(f"{tmp}{suffix}").unlink(missing_ok=True)
        for path in sorted(old.files, key=lambda p: p.is_dir()):  # files, then their folders
            if path.is_dir():
                _rmdir(path)
            else:
                path.unlink(missing_ok=True)
        with self:
            self._db = sql.connect(self.path)
            export.export(self._db, self.data)
        self.notice = (
            f"converted {self.data} from the old layout (a JSON file per run) into "
            f"{self.path}: {len(old.rows)} runs, {len(old.traces)} traces"
            + (", the manifest" if old.manifest is not None else "")
            + (", the timing pass" if old.timing is not None else "")
            + "; the old files are removed"
        )
        return self.notice

    def remove_stale_temporaries(self) -> int:
        """Delete leftovers of interrupted writes in the report directory; returns how many."""
        removed = 0
        dirs = [self.out, self.data, self.data / "runs", self.data / "traces"]
        dirs += [self.out / "figures", self.out / "tables"]
        for directory in dirs:
            if not directory.is_dir():
                continue
            for path in directory.glob(f"*{TMP_SUFFIX}"):
                if is_stale_temporary(path):
                    path.unlink(missing_ok=True)
                    removed += 1
        return removed

    # --- the resume cache ------------------------------------------------------------------------
    def save_results(self, results: Sequence[dict[str, Any]]) -> None:
        """The results of one finished unit ({"row": ..., "trace": ... or None} each), in one
        transaction: a reader sees all of them or none. A row the schema refuses raises a
        SchemaError naming the run and the column, and nothing of the batch is written."""
        rows = [r["row"] for r in results]
        traces = [(r["row"]["run_id"], r["trace"]) for r in results if r.get("trace") is not None]
        db = self._conn()
        with sql.transaction(db):
            sql.save(db, rows, traces)

    def load_rows(self, run_ids: Iterable[str]) -> dict[str, dict[str, Any]]:
        """The stored rows of these runs (one query), by run id; absent runs are left out."""
        return sql.load_rows(self._conn(), list(run_ids))

    def load_columns(self, run_ids: Iterable[str]) -> tuple[list[str], dict[str, list[Any]]]:
        """The stored rows of these runs by column (one query): (run ids, {name: values}),
        an extra column's value `sql.ABSENT` where the row has none (`sql.load_columns`)."""
        return sql.load_columns(self._conn(), list(run_ids))

    def traced(self, run_ids: Iterable[str]) -> set[str]:
        """Which of these runs have a stored trace (one query)."""
        return sql.traced(self._conn(), list(run_ids))

    def load_trace(self, rid: str) -> dict[str, np.ndarray] | None:
        try:
            return sql.load_trace(self._conn(), rid)
        except trace_blobs.TraceDamaged as exc:
            raise sql.StoreError(
                f"{self.path}: damaged trace of run {rid} ({exc}); rerun `compare`"
            ) from None

    def prune(self, version: str) -> int:
        """Drop cached rows of other code versions (never reusable) with their traces. Rows of
        the current version stay, even of experiments this compare did not run."""
        db = self._conn()
        with sql.transaction(db):
            dropped = db.execute("DELETE FROM runs WHERE code_version IS NOT ?", (version,))
            if dropped.rowcount:
                sql.bump(db)
        db.execute("PRAGMA wal_checkpoint(TRUNCATE)")
        return dropped.rowcount

    def validate(self) -> dict[str, Any]:
        """The report's data, checked against its meaning: a manifest with a list of
        experiments, every run it counts, and every stored value within its column's rule
        (RMS >= 0, a known status, ...). Returns the manifest; raises a one-line StoreError
        naming what is missing or damaged."""
        try:
            manifest = self.read_manifest()
            if not isinstance(manifest.get("experiments"), list):
                raise sql.StoreError(
                    f"{self.path}: damaged (no list of experiments); rerun `compare`"
                )
            damage = schema.manifest_damage(manifest)
            if damage is not None:
                raise sql.StoreError(f"{self.path}: damaged ({damage}); rerun `compare`")
            db = self._conn()
            absent = frozenset(sql.missing_core(db))  # an older read-only database
            counts = db.execute(schema.violations_sql(absent=absent)).fetchone()
            for col, n in zip(schema.violation_columns(absent), counts, strict=True):
                if n:
                    raise sql.StoreError(
                        f"{self.path}: damaged ({n} runs with {col.name} outside "
                        f"{col.allowed}); rerun `compare`"
                    )
            shown = db.execute(f"SELECT count(*) FROM {schema.REPORT_UNORDERED}").fetchone()[0]
        except sqlite3.DatabaseError as exc:
            raise sql.StoreError(
                f"{self.path}: damaged ({sql.short(exc)}); rerun `compare`"
            ) from None
        except ValueError as exc:  # a manifest part that is not JSON
            raise sql.StoreError(f"{self.path}: damaged manifest ({sql.short(exc)})") from None
        expected = (manifest.get("settings") or {}).get("runs")
        if isinstance(expected, int) and shown != expected:
            raise sql.StoreError(
                f"{self.path}: damaged ({shown} report runs, the manifest counts {expected}); "
                "rerun `compare --resume` to rebuild it from the saved runs"
            )
        self._check_traces(manifest)
        return manifest

    def _check_traces(self, manifest: dict[str, Any]) -> None:
        """Every trace a figure draws (a cell's `trace_run_id`) of a run that did not fail is
        stored: a missing one would leave its line out of the figure without a word."""
        wanted = [
            cell["trace_run_id"]
            for e in manifest["experiments"]
            if isinstance(e, dict)
            for cell in e.get("cells") or ()
            if isinstance(cell, dict) and isinstance(cell.get("trace_run_id"), str)
        ]
        have = sql.traced(self._conn(), wanted) if wanted else set()
        lost = [rid for rid in wanted if rid not in have]
        rows = sql.load_rows(self._conn(), lost) if lost else {}
        # a run that failed before its first step (construction, a dead worker) has no trace
        missing = [rid for rid in lost if rows.get(rid, {}).get("status") != "failed"]
        if missing:
            raise sql.StoreError(
                f"{self.path}: {len(missing)} of the {len(wanted)} traces the figures draw are "
                f"missing (run {missing[0]}, ...); rerun `compare --resume`, which runs them again"
            )

    def count(self) -> int:
        return self._conn().execute("SELECT count(*) FROM runs").fetchone()[0]

    # --- the report's inputs ---------------------------------------------------------------------
    def write_report(
        self,
        rows: Sequence[dict[str, Any]],
        manifest: dict[str, Any],
        run_ids: Sequence[str] | None = None,
    ) -> None:
        """The report's runs and its manifest in one transaction, then the exports.
        `run_ids` (the rows' run ids, in order) spares reading every row for its id: a caller
        whose rows are built when read (workbench.study.row_table) passes them."""
        db = self._conn()
        with sql.transaction(db):
            self._report_rows(db, rows, run_ids)
            sql.put_document(db, "manifest", _manifest_parts(manifest))
        self._export(db)

    def _report_rows(
        self, db: sqlite3.Connection, rows: Sequence[dict[str, Any]], run_ids: Sequence[str] | None
    ) -> None:
        ids = [r["run_id"] for r in rows] if run_ids is None else list(run_ids)
        stored = {r[0] for r in db.execute("SELECT run_id FROM runs")} if ids else set()
        missing = [rows[i] for i, rid in enumerate(ids) if rid not in stored]
        if missing:
            sql.save(db, missing, [])
        sql.set_report(db, ids)

    def _export(self, db: sqlite3.Connection) -> None:
        export.export(db, self.data)
        db.execute("PRAGMA wal_checkpoint(TRUNCATE)")

    def read_runs_table(self) -> Any:
        """The report's runs as a DataFrame (the same table as data/runs.csv)."""
        return export.frame(self._conn())

    def read_all_runs(self) -> Any:
        """Every stored run (the whole resume cache) as a DataFrame."""
        return export.frame(self._conn(), "runs")

    def write_manifest(self, manifest: dict[str, Any]) -> None:
        with sql.transaction(self._conn()) as db:
            sql.put_document(db, "manifest", _manifest_parts(manifest))

    def read_manifest(self) -> dict[str, Any]:
        parts = sql.get_document(self._conn(), "manifest")
        if parts is None:
            raise sql.StoreError(f"{self.path}: no manifest; run `compare` or `study` first")
        return {k: json.loads(v) for k, v in parts.items()}

    # --- the timing pass (workbench.study.timing) ------------------------------------------------
    def write_timing(self, doc: dict[str, Any]) -> None:
        with sql.transaction(self._conn()) as db:
            sql.put_document(db, "timing", _timing_parts(doc))

    def read_timing(self) -> dict[str, Any] | None:
        """The timing document, or None when absent or unreadable."""
        parts = sql.get_document(self._conn(), "timing")
        try:
            doc = {k: json.loads(v) for k, v in (parts or {}).items()}
        except ValueError:
            return None
        return doc if isinstance(doc.get("rows"), list) else None

    def remove_timing(self) -> None:
        """A compare without the timing pass must not show an older pass's times."""
        with sql.transaction(self._conn()) as db:
            db.execute("DELETE FROM documents WHERE doc = 'timing'")


def _rmdir(path: Path) -> None:
    with contextlib.suppress(OSError):  # something else lives there: leave it
        path.rmdir()


def _manifest_parts(manifest: dict[str, Any]) -> dict[str, str]:
    return {str(k): json.dumps(v, default=_json_default) for k, v in manifest.items()}


def _timing_parts(doc: dict[str, Any]) -> dict[str, str]:
    clean = {"meta": doc["meta"], "rows": [_clean_row(r) for r in doc["rows"]]}
    return {k: json.dumps(v) for k, v in clean.items()}


def _clean_row(row: dict[str, Any]) -> dict[str, Any]:
    return {
        k: [schema.plain(x) for x in v] if isinstance(v, list) else schema.plain(v)
        for k, v in row.items()
    }


def _json_default(obj: Any) -> Any:
    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    return str(obj)
