"""The engine's rows kept by column (workbench.study.row_table): every row reads back as it
was stored, keys, types and float bits included."""

from __future__ import annotations

import math
import struct

from workbench.study.row_table import RowTable


def _bits(x: float) -> bytes:
    return struct.pack("<d", x)


def _same(a: dict, b: dict) -> bool:
    if set(a) != set(b):
        return False
    for k in a:
        x, y = a[k], b[k]
        if type(x) is not type(y):
            return False
        if isinstance(x, float):
            if _bits(x) != _bits(y):
                return False
        elif x != y:
            return False
    return True


ROWS = {
    "r0": {"run_id": "r0", "label": "TDC", "seed": 0, "rms": 0.25, "fail_step": None,
           "batched": True, "status": "ok"},
    # NaN and -0.0 in a float column, a missing key, a new column
    "r1": {"run_id": "r1", "label": "TDC", "seed": 1, "rms": math.nan, "status": "diverged",
           "effort": -0.0},
    # an int where the float column had floats: the column becomes a list, floats kept
    "r2": {"run_id": "r2", "label": "MPC", "seed": 2, "rms": 3, "batched": False,
           "fail_step": 17, "status": "failed", "reason": "step raised"},
    "r3": {"run_id": "r3", "label": "MPC", "seed": 3, "effort": 1e-300, "info_solves": 20},
}  # fmt: skip


def test_rows_read_back_exactly_with_their_keys_and_types() -> None:
    table = RowTable()
    for rid, row in ROWS.items():
        table[rid] = dict(row)
    assert len(table) == 4 and list(table) == list(ROWS)
    for rid, row in ROWS.items():
        assert _same(table[rid], row), rid
    assert "r9" not in table and table.get("r9") is None
    assert [r["seed"] for r in table.values()] == [0, 1, 2, 3]


def test_a_row_stored_again_replaces_the_old_one_without_its_old_keys() -> None:
    table = RowTable(ROWS.items())
    table["r0"] = {"run_id": "r0", "seed": 0, "status": "failed"}
    assert _same(table["r0"], {"run_id": "r0", "seed": 0, "status": "failed"})
    assert len(table) == 4
    assert _same(table["r1"], ROWS["r1"])


def test_a_read_row_is_a_copy() -> None:
    table = RowTable(ROWS.items())
    row = table["r0"]
    row["rms"] = 99.0
    assert table["r0"]["rms"] == 0.25


def test_columns_and_ordered_rows() -> None:
    table = RowTable(ROWS.items())
    assert table.column("status") == ["ok", "diverged", "failed", None]
    assert table.column("batched") == [True, None, False, None]
    assert table.column("effort", "-") == ["-", -0.0, "-", 1e-300]
    assert table.column("nope") == [None] * 4
    rows = table.ordered(["r3", "missing", "r1"])
    assert len(rows) == 2
    assert _same(rows[0], ROWS["r3"]) and _same(rows[1], ROWS["r1"])
    assert [r["run_id"] for r in rows] == ["r3", "r1"]
    assert [r["run_id"] for r in rows[:1]] == ["r3"]


def test_repeated_strings_are_shared() -> None:
    table = RowTable()
    for i in range(3):
        table[f"r{i}"] = {"label": "".join(["T", "D", "C"])}  # a new str object each time
    labels = table.column("label")
    assert labels[0] is labels[1] is labels[2]


def test_rows_added_as_a_batch_equal_rows_stored_one_by_one() -> None:
    one, many = RowTable(), RowTable()
    first, rest = list(ROWS.items())[:1], list(ROWS.items())[1:]
    for rid, row in ROWS.items():
        one[rid] = dict(row)
    many.extend([dict(r) for _, r in first])
    many.extend([dict(r) for _, r in rest])  # new columns, a float column turned list
    assert list(many) == list(one)
    for rid in ROWS:
        assert _same(many[rid], one[rid]) and _same(many[rid], ROWS[rid]), rid
    assert many.column("effort") == one.column("effort")
    # a batch with a run id already there replaces that row
    many.extend([{"run_id": "r1", "status": "ok"}, {"run_id": "r4", "seed": 4}])
    assert _same(many["r1"], {"run_id": "r1", "status": "ok"}) and many["r4"]["seed"] == 4
    assert len(many) == 5


def _by_column(rows: dict[str, dict], absent: object) -> tuple[list[str], dict[str, list]]:
    names: dict[str, None] = {}
    for row in rows.values():
        names.update(dict.fromkeys(row))
    names["never"] = None  # a column no row has: no column of the table
    cols = {n: [row.get(n, absent) for row in rows.values()] for n in names}
    return list(rows), cols


def test_rows_added_by_column_equal_rows_added_as_a_batch() -> None:
    absent = object()
    ids, cols = _by_column(ROWS, absent)
    batch, by_column = RowTable(), RowTable()
    batch.extend([dict(r) for r in ROWS.values()])
    by_column.extend_columns(ids, cols, absent=absent)
    assert list(by_column) == list(batch)
    for rid in ROWS:
        assert _same(by_column[rid], batch[rid]) and list(by_column[rid]) == list(batch[rid])
    assert "never" not in by_column["r0"] and by_column.column("never") == [None] * 4
    for name in ("rms", "effort", "batched", "status", "info_solves"):
        assert by_column.column(name) == batch.column(name) or name == "rms"
    # later rows go in as they always did: a new column, a float column meeting an int
    more = [{"run_id": "r5", "rms": 1, "extra": "x"}, {"run_id": "r6", "effort": 2.5}]
    batch.extend([dict(r) for r in more])
    by_column.extend([dict(r) for r in more])
    for rid in [*ROWS, "r5", "r6"]:
        assert _same(by_column[rid], batch[rid]), rid
    labels = by_column.column("label")
    assert labels[0] is labels[1]  # repeated strings shared, as ever


def test_rows_added_by_column_into_a_filled_table_replace_as_a_batch_does() -> None:
    absent = object()
    table = RowTable(list(ROWS.items())[:2])
    ids, cols = _by_column({"r1": {"run_id": "r1", "status": "ok"}, "r7": {"seed": 7}}, absent)
    table.extend_columns(ids, cols, absent=absent)
    assert _same(table["r1"], {"run_id": "r1", "status": "ok"}) and table["r7"] == {"seed": 7}
    assert len(table) == 3
