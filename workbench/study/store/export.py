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
from pathlib import Path
from typing import Any

import numpy as np

from workbench.study.store import schema as S
from workbench.study.store import sql as Q
from workbench.study.store.files import atomic_write_bytes, atomic_write_text


def frame(db: sqlite3.Connection, source: str = "report") -> Any:
    """The runs of `source` (the `report` view, in its order, or the whole `runs` cache)."""
    import pandas as pd  # here: `run` and `list` start without pandas

    kinds = Q.extras(db)
    names = (*S.CORE_NAMES, *kinds)
    order = " ORDER BY scenario_digest, spec_key, seed" if source == "runs" else ""
    absent = set(Q.missing_core(db))  # an older read-only database: those are empty
    cols = ", ".join(f"NULL AS {S.quote(n)}" if n in absent else S.quote(n) for n in names)
    data = db.execute(f"SELECT {cols} FROM {source}{order}").fetchall()
    columns: dict[str, Any] = {}
    for i, name in enumerate(names):
        values = [r[i] for r in data]
        if name in S.FLAGS:
            columns[name] = [None if v is None else bool(v) for v in values]
        elif name in kinds:
            if all(v is None for v in values):
                continue
            columns[name] = [S.decode_extra(kinds[name], v) for v in values]
        elif name in S.REALS or (name in S.INTEGERS and None in values):
            columns[name] = np.array(values, dtype=float)
        elif name in S.INTEGERS:
            columns[name] = np.array(values, dtype=np.int64)
        else:
            columns[name] = values
    return pd.DataFrame(columns)


def has_parquet() -> bool:
    return importlib.util.find_spec("pyarrow") is not None


def export(db: sqlite3.Connection, data: Path) -> None:
    """data/runs.csv (always) and data/runs.parquet (with pyarrow; a stale one is removed).
    Skipped when the files on disk are this revision's own export (a resume that reused every
    run), as the stamp in `meta` says: revision, and each file's size and time."""
    csv, parquet = data / "runs.csv", data / "runs.parquet"
    with_parquet = has_parquet()
    rev = Q.revision(db)
    row = db.execute("SELECT value FROM meta WHERE key = 'export'").fetchone()
    if row is not None and row[0] == _stamp(rev, csv, parquet if with_parquet else None):
        return
    runs = frame(db)
    atomic_write_text(csv, runs.to_csv(index=False))
    if with_parquet:
        atomic_write_bytes(parquet, parquet_bytes(runs))
    else:
        parquet.unlink(missing_ok=True)
    stamp = _stamp(rev, csv, parquet if with_parquet else None)
    with Q.transaction(db):
        db.execute("INSERT OR REPLACE INTO meta VALUES ('export', ?)", (stamp,))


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
