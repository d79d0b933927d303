"""The typed schema of the results database: tables, the checked columns of a run row, and the
conversion of a row (a flat dict) to and from its database values.

A run row has core columns that every row of every study has (identity, status, seed, the
accuracy metrics, in the order the runs table has always had) and extra columns that only some
controllers give (`info_*` keys of `controller.info()`). Core columns are typed and checked by
SQLite itself (a STRICT table with one named CHECK per column), so a row that violates them is
refused however it gets written. An extra column is added (`ALTER TABLE ADD COLUMN`, type ANY)
the first time a key appears; its kind (a plain value, a flag, or JSON for lists and tables) is
recorded in `columns` so a row reads back as it was written.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from workbench.sim.metrics import WINDOW_STARTS, window_column

SCHEMA_VERSION = 1
STATUSES = ("ok", "failed", "diverged")
AXES = ("x", "y", "z")


@dataclass(frozen=True)
class Column:
    """A core column: SQL type, the CHECK that SQLite enforces, and what it allows (in words)."""

    name: str
    sql: str  # TEXT, INTEGER, REAL
    check: str = ""  # SQL condition on the column (NULL always passes, as in SQL)
    allowed: str = ""
    not_null: bool = False
    flag: bool = False  # a bool, stored 0/1

    def ddl(self) -> str:
        parts = [f'"{self.name}" {self.sql}']
        if self.name == "run_id":
            parts.append("PRIMARY KEY")
        if self.not_null:
            parts.append("NOT NULL")
        if self.check:
            parts.append(f'CONSTRAINT "{self.name}" CHECK ({self.check})')
        return " ".join(parts)


def _nonneg(name: str, sql: str = "REAL") -> Column:
    return Column(name, sql, f'"{name}" >= 0', "a number >= 0 or NULL")


def _flag(name: str) -> Column:
    return Column(name, "INTEGER", f'"{name}" IN (0, 1)', "true or false", flag=True)


def _text(name: str, not_null: bool = False) -> Column:
    return Column(name, "TEXT", "", "text", not_null=not_null)


_STATUS_SQL = ", ".join(f"'{s}'" for s in STATUSES)
# The order of the runs table (and of data/runs.csv): the metrics row, then the run's labels.
CORE: tuple[Column, ...] = (
    _text("scenario", not_null=True),
    _text("scenario_digest", not_null=True),
    _text("controller"),
    Column("seed", "INTEGER", '"seed" >= 0', "an integer in [0, 2**63)", not_null=True),
    Column("status", "TEXT", f'"status" IN ({_STATUS_SQL})', f"one of {', '.join(STATUSES)}", True),
    _text("reason"),
    _nonneg("fail_time"),
    _flag("used_oracle"),
    _flag("used_nominal_model"),
    _nonneg("n_steps", "INTEGER"),
    _nonneg("duration"),
    *(_nonneg(f"{m}_{a}") for a in AXES for m in ("rms_whole", "rms_steady", "max_err")),
    *(_nonneg(f"max_err_steady_{a}") for a in AXES),
    *(_nonneg(window_column(w, a)) for w in WINDOW_STARTS for a in AXES),
    _nonneg("effort"),
    Column("saturation", "REAL", '"saturation" BETWEEN 0 AND 1', "a share in [0, 1] or NULL"),
    _nonneg("max_abs_tau"),
    *(_nonneg(f"step_us_{s}") for s in ("mean", "median", "p95", "max")),
    _nonneg("run_compute_s"),
    _nonneg("wall_s"),
    _flag("batched"),
    Column("run_id", "TEXT", 'length("run_id") > 0', "a non-empty run id", True),
    _text("spec_key", not_null=True),
    _text("spec_name"),
    _text("label"),
    _nonneg("fail_step", "INTEGER"),
    _text("code_version"),
    Column("run_deadline_s", "REAL", '"run_deadline_s" > 0', "a number of seconds > 0 or NULL"),
)
CORE_BY_NAME = {c.name: c for c in CORE}
CORE_NAMES = tuple(c.name for c in CORE)
FLAGS = frozenset(c.name for c in CORE if c.flag)
INTEGERS = frozenset(c.name for c in CORE if c.sql == "INTEGER" and not c.flag)
REALS = frozenset(c.name for c in CORE if c.sql == "REAL")
SEED_LIMIT = 2**63

KINDS = ("value", "flag", "json")  # of an extra column
# the body velocity of a stored trace (float64 in a zlib container, the trace's samples): a table
# of its own, so a database written before it existed gains it when a writer opens it, and a
# reader of such a database finds traces without a velocity
VELOCITY_TABLE = (
    "CREATE TABLE IF NOT EXISTS trace_velocity (run_id TEXT PRIMARY KEY "
    "REFERENCES traces (run_id) ON DELETE CASCADE, nu BLOB NOT NULL) STRICT"
)

TABLES = (
    "CREATE TABLE meta (key TEXT PRIMARY KEY, value TEXT NOT NULL) STRICT",
    f"CREATE TABLE runs ({', '.join(c.ddl() for c in CORE)}) STRICT",
    "CREATE INDEX runs_version ON runs (code_version)",
    # the extra columns of runs, in the order they were added, with their kind
    "CREATE TABLE columns (name TEXT PRIMARY KEY, kind TEXT NOT NULL "
    f"CHECK (kind IN ({', '.join(repr(k) for k in KINDS)})), position INTEGER NOT NULL) STRICT",
    # the small trace of a run that figures use: float64 arrays in a zlib container
    "CREATE TABLE traces (run_id TEXT PRIMARY KEY REFERENCES runs (run_id) ON DELETE CASCADE, "
    "samples INTEGER NOT NULL CHECK (samples >= 0), "
    "estimates INTEGER NOT NULL CHECK (estimates >= 0), "
    "t BLOB NOT NULL, eta BLOB NOT NULL, eta_r BLOB NOT NULL, eta_hat BLOB NOT NULL, "
    "tau BLOB NOT NULL, step_us_percentiles BLOB NOT NULL, "
    f"status TEXT NOT NULL CHECK (status IN ({_STATUS_SQL})), "
    "fail_time REAL CHECK (fail_time >= 0)) STRICT",
    VELOCITY_TABLE,
    # the runs of the report last written from this directory, in no particular order
    "CREATE TABLE report_runs (run_id TEXT PRIMARY KEY "
    "REFERENCES runs (run_id) ON DELETE CASCADE) STRICT, WITHOUT ROWID",
    # the manifest (one row per top-level part) and the timing pass's document, as JSON text
    "CREATE TABLE documents (doc TEXT NOT NULL CHECK (doc IN ('manifest', 'timing')), "
    "part TEXT NOT NULL, body TEXT NOT NULL, PRIMARY KEY (doc, part)) STRICT",
    "CREATE VIEW report AS SELECT runs.* FROM runs JOIN report_runs USING (run_id) "
    "ORDER BY scenario_digest, spec_key, seed",
)
# the report's runs without the view's order: what a count over them reads (the ORDER BY
# would sort every row only to count them)
REPORT_UNORDERED = "(SELECT runs.* FROM runs JOIN report_runs USING (run_id))"


class SchemaError(ValueError):
    """A row (or a value) the schema refuses; the message names the run and the column."""


def quote(name: str) -> str:
    return '"' + name.replace('"', '""') + '"'


def _finite_or_none(value: float) -> float | None:
    return value if math.isfinite(value) else None


def plain(value: Any) -> Any:
    """A database value for one row value: numpy scalars as Python, non-finite floats as NULL
    (as the JSON cache always stored them), everything else as it is."""
    kind = type(value)
    if kind is float:
        return value if value - value == 0.0 else None  # NaN and inf give NaN
    if kind is str or kind is int or kind is bool or value is None:
        return value
    if isinstance(value, np.generic):
        return plain(value.item())
    if isinstance(value, float):
        return _finite_or_none(float(value))
    return value


def extra_kind(value: Any) -> str | None:
    """The kind of a new extra column from its first value (None: not known yet)."""
    value = plain(value)
    if value is None:
        return None
    if isinstance(value, bool):
        return "flag"
    if isinstance(value, (int, float, str)):
        return "value"
    return "json"


def encode_extra(name: str, kind: str, value: Any, rid: str) -> Any:
    value = plain(value)
    if value is None:
        return None
    if kind == "json":
        return json.dumps(_jsonable(value), default=str)
    if kind == "flag":
        if not isinstance(value, bool):
            raise SchemaError(f"run {rid}: {name} = {value!r}: the column holds true or false")
        return value
    if isinstance(value, (int, float, str)):
        return value
    raise SchemaError(f"run {rid}: {name} = {value!r}: the column holds numbers or text")


def decode_extra(kind: str, value: Any) -> Any:
    if value is None:
        return None
    if kind == "flag":
        return bool(value)
    if kind == "json":
        return json.loads(value)
    return value


def _jsonable(value: Any) -> Any:
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, dict):
        return {str(k): _jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_jsonable(v) for v in value]
    return plain(value)


def explain(column: str, value: Any, rid: str) -> str:
    """One line for a value that a core column refuses."""
    col = CORE_BY_NAME.get(column)
    allowed = col.allowed if col is not None else "a value of the column's type"
    if col is not None and col.not_null and value is None:
        allowed += " (required)"
    return f"run {rid}: {column} = {value!r}: allowed {allowed}"


def check_core(row: dict[str, Any]) -> str | None:
    """The first core column of `row` that the schema refuses, explained; None if none.

    Only used to explain a refusal (SQLite enforces the schema): the same rules in Python."""
    rid = str(row.get("run_id"))
    for col in CORE:
        value = plain(row.get(col.name))
        if value is None:
            if col.not_null:
                return explain(col.name, None, rid)
            continue
        if col.flag:
            ok = value in (0, 1) and not isinstance(value, str)
        elif col.sql == "TEXT":
            ok = isinstance(value, str)
        elif col.sql == "INTEGER":
            ok = isinstance(value, (int, float)) and float(value).is_integer()
            ok = ok and 0 <= value < SEED_LIMIT
        else:
            ok = isinstance(value, (int, float)) and not isinstance(value, bool)
            ok = ok and value >= 0 and (col.name != "saturation" or value <= 1)
        if ok and col.name == "status":
            ok = value in STATUSES
        if ok and col.name == "run_id":
            ok = len(value) > 0
        if not ok:
            return explain(col.name, value, rid)
    return None


def violations_sql(table: str = "runs", absent: frozenset[str] = frozenset()) -> str:
    """One query: per core column, how many stored rows break its rule (0 for a database
    written through the schema; a file edited around its checks shows here). `absent`: core
    columns an older database does not have (nothing to check)."""
    terms = []
    for col in violation_columns(absent):
        rule = [f"coalesce(NOT ({col.check}), 0)"] if col.check else []
        if col.not_null:
            rule.append(f"({quote(col.name)} IS NULL)")
        if col.sql != "TEXT" and not col.flag:
            rule.append(
                f"coalesce(typeof({quote(col.name)}) NOT IN ('integer', 'real', 'null'), 0)"
            )
        if rule:
            terms.append(f"coalesce(sum({' OR '.join(rule)}), 0)")
    return f"SELECT {', '.join(terms)} FROM {table}"


def violation_columns(absent: frozenset[str] = frozenset()) -> list[Column]:
    """The columns of `violations_sql`, in its order."""
    return [
        c
        for c in CORE
        if (c.check or c.not_null or (c.sql != "TEXT" and not c.flag)) and c.name not in absent
    ]


# the manifest's parts and the type each must have (what the report reads them as)
MANIFEST_PARTS: dict[str, type] = {
    "experiments": list,
    "studies": list,
    "controllers": list,
    "scenarios": list,
    "actuator_limits": list,
    "assumptions": list,
    "provenance": dict,
    "settings": dict,
}


def manifest_damage(manifest: dict[str, Any]) -> str | None:
    """Which part of a manifest has the wrong type, in words, or None."""
    for part, kind in MANIFEST_PARTS.items():
        if part in manifest and not isinstance(manifest[part], kind):
            return (
                f"the manifest's {part} is a {type(manifest[part]).__name__}, not a {kind.__name__}"
            )
    return None
