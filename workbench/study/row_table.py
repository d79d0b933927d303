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
        # a column: array('d') while every value is a float, else a list (absent: _ABSENT);
        # `_has[name]` marks which rows hold a value in an array column
        self._columns: dict[str, array | list] = {}
        self._has: dict[str, bytearray] = {}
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
            if isinstance(col, array):
                if self._has[name][i]:
                    row[name] = col[i]
            else:
                value = col[i]
                if value is not _ABSENT:
                    row[name] = value
        return row

    def __setitem__(self, run_id: str, row: dict[str, Any]) -> None:
        i = self._index.get(run_id)
        if i is None:
            i = self._index[run_id] = len(self._ids)
            self._ids.append(run_id)
            for name, col in self._columns.items():
                if isinstance(col, array):
                    col.append(0.0)
                    self._has[name].append(0)
                else:
                    col.append(_ABSENT)
        else:  # a row again: forget the old values first
            for name, col in self._columns.items():
                if isinstance(col, array):
                    self._has[name][i] = 0
                else:
                    col[i] = _ABSENT
        for name, value in row.items():
            self._put(name, i, value)

    def _put(self, name: str, i: int, value: Any) -> None:
        col = self._columns.get(name)
        if col is None:
            col = self._new_column(name, type(value) is float)
        if isinstance(col, array):
            if type(value) is float:
                col[i] = value
                self._has[name][i] = 1
                return
            col = self._as_list(name)
        if type(value) is str:
            value = self._strings.setdefault(value, value)
        col[i] = value

    def _new_column(self, name: str, floats: bool) -> array | list:
        n = len(self._ids)
        if floats:
            self._has[name] = bytearray(n)
            col: array | list = array("d", bytes(8 * n))
        else:
            col = [_ABSENT] * n
        self._columns[name] = col
        return col

    def _as_list(self, name: str) -> list:
        """A float column that meets another type becomes a list (its floats as they were)."""
        col, has = self._columns[name], self._has.pop(name)
        values = [v if h else _ABSENT for v, h in zip(col, has, strict=True)]
        self._columns[name] = values
        return values

    def column(self, name: str, default: Any = None) -> list[Any]:
        """One column's values in insertion order (`default` where a row lacks the key): a
        count over 100,000 rows without building one dict per row."""
        col = self._columns.get(name)
        if col is None:
            return [default] * len(self._ids)
        if isinstance(col, array):
            return [v if h else default for v, h in zip(col, self._has[name], strict=True)]
        return [default if v is _ABSENT else v for v in col]

    def ordered(self, run_ids: Iterable[str]) -> Sequence[dict[str, Any]]:
        """The rows of these run ids (those present), in that order, each built when read."""
        return _Rows(self, [r for r in run_ids if r in self._index])


class _Rows(Sequence[dict[str, Any]]):
    """Rows of a RowTable in a given order, built one at a time as they are read."""

    def __init__(self, table: RowTable, run_ids: list[str]) -> None:
        self._table, self._ids = table, run_ids

    def __len__(self) -> int:
        return len(self._ids)

    def __getitem__(self, i):  # type: ignore[override]
        if isinstance(i, slice):
            return [self._table[r] for r in self._ids[i]]
        return self._table[self._ids[i]]
