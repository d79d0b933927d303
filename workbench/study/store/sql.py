"""The database connection and the statements every writer and reader shares.

One connection per store, autocommit mode: each write is an explicit `BEGIN IMMEDIATE` ...
`COMMIT` (the write lock is taken at the start, so two writers queue, each waiting up to
BUSY_TIMEOUT_MS, and neither reads a table the other is changing). WAL journal: readers see
the last committed state while a writer works, never half a batch; a writer killed inside a
transaction leaves nothing of it. `synchronous=NORMAL` in WAL mode loses no committed batch
when a process dies (only at a power cut, and then never corrupts the file).
"""

from __future__ import annotations

import contextlib
import json
import os
import secrets
import sqlite3
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import Any

from workbench.errors import UserError
from workbench.study.store import schema
from workbench.study.store import traces as trace_blobs
from workbench.study.store.files import TMP_SUFFIX
from workbench.study.store.space import out_of_space, space_text

BUSY_TIMEOUT_MS = 120_000


class StoreError(UserError):
    """The results database (or the old files it is made from) is missing or damaged: one line
    naming the file and what is wrong."""


def short(exc: BaseException) -> str:
    text = f"{type(exc).__name__}: {exc}".splitlines()[0]
    return text if len(text) <= 160 else text[:157] + "..."


def connect(path: Path, *, readonly: bool = False) -> sqlite3.Connection:
    """Open (and, unless read-only, create) the database at `path`, schema checked."""
    try:
        if readonly:
            db = sqlite3.connect(f"{path.resolve().as_uri()}?mode=ro", uri=True,
                                 isolation_level=None, check_same_thread=False)  # fmt: skip
        else:
            if not path.exists():
                _create_whole(path)
            db = sqlite3.connect(path, isolation_level=None, check_same_thread=False)
        db.execute(f"PRAGMA busy_timeout = {BUSY_TIMEOUT_MS}")
        db.execute("PRAGMA foreign_keys = ON")
        if not readonly:
            db.execute("PRAGMA synchronous = NORMAL")
        _check_version(db, path)
        if not readonly and not _has_table(db, "trace_velocity"):
            db.execute(schema.VELOCITY_TABLE)  # a database of older code gains it
        if not readonly:
            add_missing_core(db)
    except sqlite3.DatabaseError as exc:
        if out_of_space(exc):  # a full disk is not damage: the file may be fine
            raise StoreError(space_text(path, exc)) from None
        raise StoreError(f"{path}: damaged or not a results database ({short(exc)})") from None
    except OSError as exc:
        if out_of_space(exc):
            raise StoreError(space_text(path, exc)) from None
        raise
    return db


def _create_whole(path: Path) -> None:
    """A new database with its schema, built beside and linked into place: whoever opens
    `path` finds the schema there, and of two processes creating it at once one wins.
    The schema is committed with a rollback journal, so a full disk fails that COMMIT (in WAL
    mode it would fail only the checkpoint at close, silently, leaving a truncated file), and
    the file is checked before it is linked into place."""
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.{secrets.token_hex(4)}{TMP_SUFFIX}")
    try:
        db = sqlite3.connect(tmp, isolation_level=None)
        try:
            with transaction(db):
                create(db)
            mode = db.execute("PRAGMA journal_mode = WAL").fetchone()[0]  # kept in the file
            check = db.execute("PRAGMA quick_check").fetchone()[0]
            if mode != "wal" or check != "ok":
                raise sqlite3.DatabaseError(f"a new database did not check ({mode}, {check})")
        finally:
            db.close()
        with contextlib.suppress(FileExistsError):
            os.link(tmp, path)
    finally:
        for suffix in ("", "-wal", "-shm"):
            Path(f"{tmp}{suffix}").unlink(missing_ok=True)


def _has_table(db: sqlite3.Connection, name: str) -> bool:
    sql = "SELECT 1 FROM sqlite_master WHERE type = 'table' AND name = ?"
    return db.execute(sql, (name,)).fetchone() is not None


def create(db: sqlite3.Connection) -> None:
    for statement in schema.TABLES:
        db.execute(statement)
    db.execute("INSERT INTO meta VALUES ('schema_version', ?)", (str(schema.SCHEMA_VERSION),))
    db.execute("INSERT INTO meta VALUES ('revision', '0')")


def bump(db: sqlite3.Connection) -> None:
    """Count a change of the runs or of the report's runs (inside the caller's transaction):
    an export of an unchanged revision is already on disk."""
    db.execute("UPDATE meta SET value = CAST(value AS INTEGER) + 1 WHERE key = 'revision'")


def revision(db: sqlite3.Connection) -> str:
    row = db.execute("SELECT value FROM meta WHERE key = 'revision'").fetchone()
    return "" if row is None else str(row[0])


def _check_version(db: sqlite3.Connection, path: Path) -> None:
    if not _has_table(db, "meta"):
        raise StoreError(f"{path}: not a results database (no meta table)")
    row = db.execute("SELECT value FROM meta WHERE key = 'schema_version'").fetchone()
    if row is None or row[0] != str(schema.SCHEMA_VERSION):
        found = "none" if row is None else row[0]
        raise StoreError(
            f"{path}: schema version {found}, this code reads version {schema.SCHEMA_VERSION}; "
            "rerun `compare` or `study` into a new directory"
        )


def missing_core(db: sqlite3.Connection) -> list[str]:
    """The core columns the runs table lacks: added to the schema after the database was
    made (a new metric such as max_err_steady_<axis>)."""
    have = {row[1] for row in db.execute("PRAGMA table_info(runs)")}
    return [name for name in schema.CORE_NAMES if name not in have]


def add_missing_core(db: sqlite3.Connection) -> None:
    """Add the missing core columns, empty for the older rows, so an older database is read
    and written as it always was (a reader of a read-only one selects them as NULL)."""
    for name in missing_core(db):
        with transaction(db):
            if name in missing_core(db):  # another writer may have added it meanwhile
                db.execute(f"ALTER TABLE runs ADD COLUMN {schema.CORE_BY_NAME[name].ddl()}")


@contextlib.contextmanager
def transaction(db: sqlite3.Connection) -> Iterator[sqlite3.Connection]:
    """BEGIN IMMEDIATE ... COMMIT, or ROLLBACK on any exception (nothing of it is kept)."""
    db.execute("BEGIN IMMEDIATE")
    try:
        yield db
    except BaseException:
        db.execute("ROLLBACK")
        raise
    db.execute("COMMIT")


# --- run rows ------------------------------------------------------------------------------------


def extras(db: sqlite3.Connection) -> dict[str, str]:
    """The extra columns of `runs` (name -> kind), in the order they were added."""
    return dict(db.execute("SELECT name, kind FROM columns ORDER BY position").fetchall())


def _add_columns(db: sqlite3.Connection, rows: Sequence[dict], known: dict[str, str]) -> None:
    """Add a column for each key no row had before (inside the caller's transaction)."""
    lower = {name.lower(): name for name in (*schema.CORE_NAMES, *known)}
    seen = {*schema.CORE_NAMES, *known}
    new: dict[str, str | None] = {}
    for row in rows:
        fresh = row.keys() - seen
        for key in (k for k in row if k in fresh):  # in the row's order: a stable table
            if not isinstance(key, str) or not key:
                raise schema.SchemaError(
                    f"run {row.get('run_id')}: column name {key!r}: not a name"
                )
            if key.lower() in lower and lower[key.lower()] != key:
                raise schema.SchemaError(
                    f"run {row.get('run_id')}: column {key!r}: clashes with column "
                    f"{lower[key.lower()]!r} (names are compared ignoring case)"
                )
            lower[key.lower()] = key
            if new.get(key) is None:
                new[key] = schema.extra_kind(row[key])
                if new[key] is not None:
                    seen.add(key)
    for key, kind in new.items():
        kind = kind or "value"  # only NULLs so far: any value will do
        db.execute(f"ALTER TABLE runs ADD COLUMN {schema.quote(key)} ANY")
        db.execute("INSERT INTO columns VALUES (?, ?, (SELECT count(*) FROM columns))", (key, kind))
        known[key] = kind


def _upsert_sql(names: Sequence[str]) -> str:
    cols = ", ".join(schema.quote(n) for n in names)
    marks = ", ".join("?" * len(names))
    sets = ", ".join(
        f"{schema.quote(n)} = excluded.{schema.quote(n)}" for n in names if n != "run_id"
    )
    return f"INSERT INTO runs ({cols}) VALUES ({marks}) ON CONFLICT (run_id) DO UPDATE SET {sets}"


def _encode(row: dict[str, Any], extra: dict[str, str]) -> list[Any]:
    get, plain = row.get, schema.plain
    values = [plain(get(name)) for name in schema.CORE_NAMES]
    rid = str(get("run_id"))
    for name, kind in extra.items():
        v = get(name)
        values.append(None if v is None else schema.encode_extra(name, kind, v, rid))
    return values


def save(db: sqlite3.Connection, rows: Sequence[dict], traces: Sequence[tuple[str, dict]]) -> None:
    """Rows (upserted by run id) and their traces, inside the caller's transaction."""
    known = extras(db)
    _add_columns(db, rows, known)
    try:
        params = [_encode(row, known) for row in rows]
        db.executemany(_upsert_sql((*schema.CORE_NAMES, *known)), params)
    except (sqlite3.IntegrityError, OverflowError, sqlite3.ProgrammingError) as exc:
        raise schema.SchemaError(_explain(rows, exc)) from None
    if rows or traces:
        bump(db)
    if traces:
        marks = ", ".join("?" * len(trace_blobs.COLUMNS))
        db.executemany(
            f"INSERT OR REPLACE INTO traces VALUES ({marks})",
            [trace_blobs.trace_row(rid, trace) for rid, trace in traces],
        )
        db.executemany(
            "INSERT OR REPLACE INTO trace_velocity VALUES (?, ?)",
            [trace_blobs.velocity_row(rid, t) for rid, t in traces if len(t.get("nu", ()))],
        )


def _explain(rows: Sequence[dict], exc: BaseException) -> str:
    for row in rows:
        why = schema.check_core(row)
        if why is not None:
            return f"results database refuses {why}"
    return f"results database refuses a row ({short(exc)})"


def decode(names: Sequence[str], kinds: dict[str, str], values: Sequence[Any]) -> dict[str, Any]:
    """A stored row as the engine wrote it (flags as bools; extra columns only where set)."""
    row: dict[str, Any] = {}
    for name, value in zip(names, values, strict=True):
        if name in schema.FLAGS:
            row[name] = None if value is None else bool(value)
        elif name in kinds:
            if value is not None:
                row[name] = schema.decode_extra(kinds[name], value)
        else:
            row[name] = value
    return row


def load_rows(db: sqlite3.Connection, run_ids: Sequence[str]) -> dict[str, dict[str, Any]]:
    kinds = extras(db)
    names = (*schema.CORE_NAMES, *kinds)
    cols = ", ".join(schema.quote(n) for n in names)
    sql = f"SELECT {cols} FROM runs WHERE run_id IN (SELECT value FROM json_each(?))"
    out = {}
    for values in db.execute(sql, (json.dumps(list(run_ids)),)):
        row = decode(names, kinds, values)
        out[row["run_id"]] = row
    return out


ABSENT = object()  # an extra column a stored row does not have (`load_columns`)


def load_columns(
    db: sqlite3.Connection, run_ids: Sequence[str]
) -> tuple[list[str], dict[str, list[Any]]]:
    """The stored rows of these runs by column, as `load_rows` decodes them, in one query:
    (their run ids, {name: values}); an extra column's value is ABSENT where `load_rows`
    leaves the key out, and an extra column that no selected row has is left out. A resume
    reads its reused rows this way, with no Python work per row."""
    kinds = extras(db)
    names = (*schema.CORE_NAMES, *kinds)
    cols = ", ".join(schema.quote(n) for n in names)
    sql = f"SELECT {cols} FROM runs WHERE run_id IN (SELECT value FROM json_each(?))"
    data = db.execute(sql, (json.dumps(list(run_ids)),)).fetchall()
    by_column = list(zip(*data, strict=True)) if data else [()] * len(names)
    out: dict[str, list[Any]] = {}
    for name, values in zip(names, by_column, strict=True):
        if name in schema.FLAGS:
            out[name] = [None if v is None else bool(v) for v in values]
        elif name in kinds:
            kind = kinds[name]
            if not any(v is not None for v in values):
                continue  # no selected row has it
            out[name] = [ABSENT if v is None else schema.decode_extra(kind, v) for v in values]
        else:
            out[name] = list(values)
    return out.get("run_id", []), out


def traced(db: sqlite3.Connection, run_ids: Sequence[str]) -> set[str]:
    sql = "SELECT run_id FROM traces WHERE run_id IN (SELECT value FROM json_each(?))"
    return {r[0] for r in db.execute(sql, (json.dumps(list(run_ids)),))}


def load_trace(db: sqlite3.Connection, rid: str) -> dict[str, Any] | None:
    cols = ", ".join(trace_blobs.COLUMNS)
    row = db.execute(f"SELECT {cols} FROM traces WHERE run_id = ?", (rid,)).fetchone()
    if row is None:
        return None
    trace = trace_blobs.trace_from_row(row)
    if _has_table(db, "trace_velocity"):
        nu = db.execute("SELECT nu FROM trace_velocity WHERE run_id = ?", (rid,)).fetchone()
        if nu is not None:
            trace["nu"] = trace_blobs.velocity_from_blob(nu[0])
    return trace


# --- the report's runs and documents -------------------------------------------------------------


def set_report(db: sqlite3.Connection, run_ids: Sequence[str]) -> None:
    """The runs of the report (inside the caller's transaction); every one must be stored."""
    shown = {r[0] for r in db.execute("SELECT run_id FROM report_runs")}
    if shown == set(run_ids):
        return
    bump(db)
    db.execute("DELETE FROM report_runs")
    try:
        db.executemany("INSERT OR IGNORE INTO report_runs VALUES (?)", [(r,) for r in run_ids])
    except sqlite3.IntegrityError:
        missing = set(run_ids) - set(load_rows(db, run_ids))
        raise schema.SchemaError(
            f"results database: the report names {len(missing)} runs that are not stored "
            f"(e.g. {sorted(missing)[0]})"
        ) from None


def put_document(db: sqlite3.Connection, doc: str, parts: dict[str, str]) -> None:
    """Replace a document (its parts as JSON text), inside the caller's transaction."""
    db.execute("DELETE FROM documents WHERE doc = ?", (doc,))
    db.executemany(
        "INSERT INTO documents VALUES (?, ?, ?)", [(doc, k, v) for k, v in parts.items()]
    )


def get_document(db: sqlite3.Connection, doc: str) -> dict[str, str] | None:
    sql = "SELECT part, body FROM documents WHERE doc = ? ORDER BY rowid"
    parts = db.execute(sql, (doc,)).fetchall()
    return dict(parts) if parts else None
