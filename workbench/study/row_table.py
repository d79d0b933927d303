"""The rows of a study in memory, by run id, kept column by column.

A study of 100,000 runs holds one metrics row per run until its report is written. As one dict
per run (some fifty keys, each value its own object, the label strings copied into every row
a worker sends) that is kilobytes per run; here a float column is one `array('d')` (8 bytes a
value), every other column one list whose repeated strings are shared, so memory per run is
what the values take. A row read back (`table[run_id]`) is a new dict with the same keys and
values (the same types; floats bit for bit, NaN included), so callers read it as before;
changing that dict does not change the table (store a row again to replace it).
"""

from __future__ import annotations

from array import array
from collections.abc import Iterable, Iterator, Mapping, Sequence
from typing import Any

_ABSENT = object()  # a key this row does not have


class RowTable(Mapping[str, dict[str, Any]]):
    """run id -> row, stored by column; `table[run_id] = row` adds or replaces a row."""

    def __init__(self, rows: Iterable[tuple[str, dict[str, Any]]] = ()) -> None:
        self._index: dict[str, int] = {}
        self._ids: list[str] = []
        # a column, in first-seen order: a list (absent: _ABSENT), or while every value is a
        # float an (array('d'), bytearray) pair, the bytearray marking the rows that hold one
        self._columns: dict[str, Any] = {}
        self._strings: dict[str, str] = {}
        for run_id, row in rows:
            self[run_id] = row

    def __len__(self) -> int:
        return len(self._ids)

    def __iter__(self) -> Iterator[str]:
        return iter(self._ids)

    def __contains__(self, run_id: object) -> bool:
        return run_id in self._index

    def __getitem__(self, run_id: str) -> dict[str, Any]:
        i = self._index[run_id]
        row: dict[str, Any] = {}
        for name, col in self._columns.items():
            if type(col) is list:
                value = col[i]
                if value is not _ABSENT:
                    row[name] = value
            elif col[1][i]:
                row[name] = col[0][i]
        return row

    def __setitem__(self, run_id: str, row: dict[str, Any]) -> None:
        i = self._index.get(run_id)
        if i is not None:  # a row again: forget the old values, then set the new ones
            for col in self._columns.values():
                if type(col) is list:
                    col[i] = _ABSENT
                else:
                    col[1][i] = 0
            for name, value in row.items():
                self._put(name, i, value)
            return
        i = self._index[run_id] = len(self._ids)
        self._ids.append(run_id)
        strings = self._strings
        get = row.get
        demote = []
        for name, col in self._columns.items():  # one pass: every column gets row i
            value = get(name, _ABSENT)
            if type(col) is list:
                if type(value) is str:
                    value = strings.setdefault(value, value)
                col.append(value)
            elif type(value) is float:
                col[0].append(value)
                col[1].append(1)
            else:
                col[0].append(0.0)
                col[1].append(0)
                if value is not _ABSENT:
                    demote.append((name, value))
        for name, value in demote:
            self._put(name, i, value)
        if len(row) > len(self._columns) or not self._columns.keys() >= row.keys():
            for name in [k for k in row if k not in self._columns]:
                self._new_column(name, type(row[name]) is float)
                self._put(name, i, row[name])

    def extend(self, rows: Sequence[dict[str, Any]]) -> None:
        """Add many rows (one finished unit's) column by column: the same table as storing
        each, at a fraction of the per-value cost. A run id already present, or twice in
        `rows`, is stored row by row (replaced)."""
        ids = [r["run_id"] for r in rows]
        if len(set(ids)) != len(ids) or any(r in self._index for r in ids):
            for run_id, row in zip(ids, rows, strict=True):
                self[run_id] = row
            return
        n0, m = len(self._ids), len(rows)
        for k, run_id in enumerate(ids):
            self._index[run_id] = n0 + k
        self._ids.extend(ids)
        names = dict.fromkeys(self._columns)
        for row in rows:
            names.update(dict.fromkeys(row))
        strings = self._strings
        for name in names:
            values = [r.get(name, _ABSENT) for r in rows]
            col = self._columns.get(name)
            if col is None:
                self._new_column(name, all(type(v) is float for v in values if v is not _ABSENT))
                col = self._columns[name]
                if type(col) is list:
                    del col[n0:]
                else:
                    del col[0][n0:], col[1][n0:]
            if type(col) is not list:
                if all(type(v) is float for v in values):
                    col[0].extend(values)
                    col[1].extend(b"\x01" * m)
                    continue
                if all(type(v) is float or v is _ABSENT for v in values):
                    col[0].extend([0.0 if v is _ABSENT else v for v in values])
                    col[1].extend([v is not _ABSENT for v in values])
                    continue
                col = self._as_list(name)
            col.extend([strings.setdefault(v, v) if type(v) is str else v for v in values])

    def extend_columns(
        self, run_ids: Sequence[str], columns: Mapping[str, Sequence[Any]], absent: Any = _ABSENT
    ) -> None:
        """Add many rows given by column ({name: one value per run id}; `absent` marks a row
        without that key): the table `extend` would make of the same rows, built column by
        column with no work per row (a resume's reused rows, `ResultStore.load_columns`)."""
        ids = list(run_ids)
        if self._ids or len(set(ids)) != len(ids):  # into a filled table: row by row, as ever
            for k, run_id in enumerate(ids):
                self[run_id] = {n: c[k] for n, c in columns.items() if c[k] is not absent}
            return
        n = len(ids)
        self._index.update(zip(ids, range(n), strict=True))
        self._ids.extend(ids)
        strings = self._strings
        for name, given in columns.items():
            values = list(given) if absent is _ABSENT else [
                _ABSENT if v is absent else v for v in given
            ]  # fmt: skip
            if len(values) != n:
                raise ValueError(f"column {name}: {len(values)} values for {n} run ids")
            present = [v for v in values if v is not _ABSENT]
            if not present:
                continue  # a key no row has is no column (as `extend` makes it)
            if all(type(v) is float for v in present):
                if len(present) == n:
                    self._columns[name] = (array("d", values), bytearray(b"\x01") * n)
                else:
                    floats = array("d", [0.0 if v is _ABSENT else v for v in values])
                    self._columns[name] = (floats, bytearray(v is not _ABSENT for v in values))
            else:
                self._columns[name] = [
                    strings.setdefault(v, v) if type(v) is str else v for v in values
                ]

    def _put(self, name: str, i: int, value: Any) -> None:
        col = self._columns[name]
        if type(col) is not list:
            if type(value) is float:
                col[0][i] = value
                col[1][i] = 1
                return
            col = self._as_list(name)
        if type(value) is str:
            value = self._strings.setdefault(value, value)
        col[i] = value

    def _new_column(self, name: str, floats: bool) -> None:
        n = len(self._ids)
        if floats:
            self._columns[name] = (array("d", bytes(8 * n)), bytearray(n))
        else:
            self._columns[name] = [_ABSENT] * n

    def _as_list(self, name: str) -> list:
        """A float column that meets another type becomes a list (its floats as they were)."""
        values, has = self._columns[name]
        out = [v if h else _ABSENT for v, h in zip(values, has, strict=True)]
        self._columns[name] = out
        return out

    def column(self, name: str, default: Any = None) -> list[Any]:
        """One column's values in insertion order (`default` where a row lacks the key): a
        count over 100,000 rows without building one dict per row."""
        col = self._columns.get(name)
        if col is None:
            return [default] * len(self._ids)
        if type(col) is not list:
            return [v if h else default for v, h in zip(col[0], col[1], strict=True)]
        return [default if v is _ABSENT else v for v in col]

    def ordered(self, run_ids: Iterable[str]) -> OrderedRows:
        """The rows of these run ids (those present), in that order, each built when read."""
        return OrderedRows(self, [r for r in run_ids if r in self._index])


class OrderedRows(Sequence[dict[str, Any]]):
    """Rows of a RowTable in a given order, built one at a time as they are read."""

    def __init__(self, table: RowTable, run_ids: list[str]) -> None:
        self._table, self._ids = table, run_ids

    @property
    def run_ids(self) -> list[str]:
        """The rows' run ids, in order, without building a row."""
        return self._ids

    def __len__(self) -> int:
        return len(self._ids)

    def __getitem__(self, i):  # type: ignore[override]
        if isinstance(i, slice):
            return [self._table[r] for r in self._ids[i]]
        return self._table[self._ids[i]]
