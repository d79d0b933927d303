"""The runs of the database as a pandas DataFrame, and its exports: data/runs.csv always,
data/runs.parquet where pyarrow is installed (the `[parquet]` extra).

The frame has the columns the runs table has always had: the core columns in their order, then
each extra column that some run of the selection has (an extra column that is empty for every
selected run is left out, as it would be absent from rows that never had the key). Flags read
as bools, numeric core columns as float64 where a run has no value (as CSV reads them).
"""

from __future__ import annotations

import importlib.util
import sqlite3
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np

from workbench.study.store import schema, sql
from workbench.study.store.files import atomic_write_bytes, atomic_write_chunks, atomic_write_text

CHUNK_ROWS = 5000  # rows per piece of the CSV export: its memory does not grow with the runs


def frame(db: sqlite3.Connection, source: str = "report") -> Any:
    """The runs of `source` (the `report` view, in its order, or the whole `runs` cache)."""
    return next(frames(db, source, chunk=None))


def frames(db: sqlite3.Connection, source: str = "report", chunk: int | None = CHUNK_ROWS) -> Any:
    """`frame(db, source)` in pieces of `chunk` rows (None: one piece), each with the whole
    selection's columns and kinds (which extra columns some run has, which integer columns
    lack a value somewhere: asked of the database first), so the pieces concatenate to the
    frame. Yields at least one (possibly empty) frame."""
    import pandas as pd  # here: `run` and `list` start without pandas

    kinds = sql.extras(db)
    names = (*schema.CORE_NAMES, *kinds)
    order = " ORDER BY scenario_digest, spec_key, seed" if source == "runs" else ""
    absent = set(sql.missing_core(db))  # an older read-only database: those are empty
    probe = [n for n in names if (n in kinds or n in schema.INTEGERS) and n not in absent]
    filled_terms = ", ".join(f"count({schema.quote(n)})" for n in probe)
    counted = schema.REPORT_UNORDERED if source == "report" else source  # no sort to count
    counts = (
        db.execute(f"SELECT count(*), {filled_terms} FROM {counted}").fetchone()
        if probe
        else (db.execute(f"SELECT count(*) FROM {counted}").fetchone()[0],)
    )
    total, filled = counts[0], dict(zip(probe, counts[1:], strict=True))
    filled.update({n: 0 for n in absent})
    kept = [n for n in names if n not in kinds or filled[n] > 0]  # an empty extra: left out
    holes = {n for n in schema.INTEGERS if n in filled and filled[n] < total}
    cols = ", ".join(f"NULL AS {schema.quote(n)}" if n in absent else schema.quote(n) for n in kept)
    cursor = db.execute(f"SELECT {cols} FROM {source}{order}")
    first = True
    while True:
        data = cursor.fetchall() if chunk is None else cursor.fetchmany(chunk)
        if not data and not first:
            return
        first = False
        columns: dict[str, Any] = {}
        by_column = list(zip(*data, strict=True)) if data else [()] * len(kept)
        for name, values in zip(kept, by_column, strict=True):  # transposed once, in C
            if name in schema.FLAGS:
                columns[name] = [None if v is None else bool(v) for v in values]
            elif name in kinds:
                kind = kinds[name]
                if kind in ("flag", "json"):
                    columns[name] = [schema.decode_extra(kind, v) for v in values]
                else:  # stored as given: nothing to decode
                    columns[name] = list(values)
            elif name in schema.REALS or name in holes:
                columns[name] = np.array(values, dtype=float)
            elif name in schema.INTEGERS:
                columns[name] = np.array(values, dtype=np.int64)
            else:
                columns[name] = values
        yield pd.DataFrame(columns)
        if chunk is None:
            return


def has_parquet() -> bool:
    return importlib.util.find_spec("pyarrow") is not None


def export(db: sqlite3.Connection, data: Path) -> None:
    """data/runs.csv (always) and data/runs.parquet (with pyarrow; a stale one is removed).
    Skipped when the files on disk are this revision's own export (a resume that reused every
    run), as the stamp in `meta` says: revision, and each file's size and time."""
    csv, parquet = data / "runs.csv", data / "runs.parquet"
    with_parquet = has_parquet()
    rev = sql.revision(db)
    row = db.execute("SELECT value FROM meta WHERE key = 'export'").fetchone()
    if row is not None and row[0] == _stamp(rev, csv, parquet if with_parquet else None):
        return
    if with_parquet:  # Parquet is written from the whole frame
        runs = frame(db)
        atomic_write_text(csv, runs.to_csv(index=False))
        atomic_write_bytes(parquet, parquet_bytes(runs))
    else:
        atomic_write_chunks(csv, csv_chunks(db))
        parquet.unlink(missing_ok=True)
    stamp = _stamp(rev, csv, parquet if with_parquet else None)
    with sql.transaction(db):
        db.execute("INSERT OR REPLACE INTO meta VALUES ('export', ?)", (stamp,))


def csv_chunks(db: sqlite3.Connection, chunk: int = CHUNK_ROWS) -> Iterator[bytes]:
    """The report's runs as CSV, piece by piece: together the bytes of
    `frame(db).to_csv(index=False)`, without holding every run as Python objects at once."""
    for i, piece in enumerate(frames(db, chunk=chunk)):
        if i and piece.empty:
            return
        yield piece.to_csv(index=False, header=i == 0).encode("utf-8")


def _stamp(rev: str, *files: Path | None) -> str:
    parts = [rev]
    for f in files:
        if f is not None:
            st = f.stat() if f.is_file() else None
            parts.append("absent" if st is None else f"{st.st_size}:{st.st_mtime_ns}")
    return "|".join(parts)


def parquet_bytes(runs: Any) -> bytes:
    """The frame as Parquet; a column mixing kinds (numbers and text) is written as text."""
    import io

    import pyarrow as pa
    import pyarrow.parquet as pq

    runs = runs.copy()
    for name in runs.columns:
        try:
            pa.array(runs[name], from_pandas=True)
        except (pa.ArrowException, TypeError, ValueError):
            runs[name] = [None if v is None else str(v) for v in runs[name]]
    buf = io.BytesIO()
    pq.write_table(pa.Table.from_pandas(runs, preserve_index=False), buf)
    return buf.getvalue()
