"""The old layout of an output directory, read once to be converted into the database:

  data/runs/<run_id>.json     one row per finished run (the resume cache; never committed)
  data/traces/<run_id>.json   the small trace of a run that figures use
  data/runs.csv               the rows of the report (also the only rows of a committed report)
  data/manifest.json          experiments, cells, settings, provenance
  data/timing.json            the serial timing pass

A cached row file that cannot be read is skipped (the old cache did the same: the run reran);
a damaged manifest, runs table or timing document is one line naming the file, and nothing is
converted. Rows come from the JSON files where there is one (exact values and types), else
from runs.csv (numbers exact, flags and integers restored by the schema's types).
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from workbench.study.store import schema
from workbench.study.store.sql import StoreError, short

OLD_NAMES = ("runs", "traces", "manifest.json", "timing.json")


@dataclass
class OldFormat:
    rows: list[dict[str, Any]] = field(default_factory=list)
    traces: list[tuple[str, dict[str, Any]]] = field(default_factory=list)
    report_ids: list[str] = field(default_factory=list)
    manifest: dict[str, Any] | None = None
    timing: dict[str, Any] | None = None
    files: list[Path] = field(default_factory=list)  # to remove once converted


def is_old_format(data: Path) -> bool:
    return any((data / name).exists() for name in OLD_NAMES)


def _json_file(path: Path) -> Any:
    try:
        return json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError) as exc:
        raise StoreError(f"{path}: damaged ({short(exc)}); rerun `compare`") from None


def read_old_format(data: Path) -> OldFormat:
    old = OldFormat()
    manifest_path = data / "manifest.json"
    if manifest_path.is_file():
        manifest = _json_file(manifest_path)
        if not isinstance(manifest, dict) or not isinstance(manifest.get("experiments"), list):
            raise StoreError(f"{manifest_path}: damaged (no list of experiments); rerun `compare`")
        damage = schema.manifest_damage(manifest)
        if damage is not None:
            raise StoreError(f"{manifest_path}: damaged ({damage}); rerun `compare`")
        old.manifest = manifest
        old.files.append(manifest_path)
    timing_path = data / "timing.json"
    if timing_path.is_file():
        doc = _json_file(timing_path)
        if not isinstance(doc, dict) or not isinstance(doc.get("rows"), list):
            raise StoreError(f"{timing_path}: damaged (no list of rows); rerun `compare`")
        old.timing = doc
        old.files.append(timing_path)
    cached = _cached_rows(data / "runs", old.files)
    table = _table_rows(data / "runs.csv", old.manifest)
    old.report_ids = [r["run_id"] for r in table]
    old.rows = list(cached.values()) + [r for r in table if r["run_id"] not in cached]
    stored = {r["run_id"] for r in old.rows}
    old.traces = _traces(data / "traces", stored, old.files)
    return old


def _cached_rows(directory: Path, files: list[Path]) -> dict[str, dict[str, Any]]:
    rows: dict[str, dict[str, Any]] = {}
    for path in sorted(directory.glob("*.json")) if directory.is_dir() else []:
        files.append(path)
        try:
            row = json.loads(path.read_text(encoding="utf-8"))
        except (OSError, ValueError):
            continue
        if (
            isinstance(row, dict)
            and row.get("run_id") == path.stem
            and schema.check_core(row) is None
        ):
            rows[path.stem] = row
    if directory.is_dir():
        files.append(directory)
    return rows


def _table_rows(path: Path, manifest: dict[str, Any] | None) -> list[dict[str, Any]]:
    """The report's rows from runs.csv, as the engine wrote them (None where the CSV is empty)."""
    expected = ((manifest or {}).get("settings") or {}).get("runs")
    if not path.is_file():
        if isinstance(expected, int) and expected > 0:  # the manifest is there, its runs are not
            raise StoreError(
                f"{path}: missing (the report's list of runs; the manifest counts {expected}); "
                "rerun `compare --resume` to rebuild it from the saved runs"
            )
        return []
    import pandas as pd

    try:
        text = {
            c.name: str for c in schema.CORE if c.sql == "TEXT"
        }  # a digest of digits stays text
        frame = pd.read_csv(path, dtype=text)
    except (OSError, ValueError) as exc:
        raise StoreError(f"{path}: damaged ({short(exc)}); rerun `compare`") from None
    if isinstance(expected, int) and len(frame) != expected:
        raise StoreError(
            f"{path}: damaged ({len(frame)} rows, the manifest counts {expected} runs); rerun "
            "`compare --resume` to rebuild it from the saved runs"
        )
    rows = []
    for record in frame.to_dict("records"):
        row = {k: _csv_value(k, v) for k, v in record.items()}
        why = schema.check_core(row)
        if why is not None:
            raise StoreError(f"{path}: damaged ({why}); rerun `compare`")
        rows.append(row)
    return rows


def _csv_value(name: str, value: Any) -> Any:
    value = schema.plain(value)
    if isinstance(value, float) and math.isnan(value):
        return None
    if name in schema.FLAGS and isinstance(value, str):
        return {"True": True, "False": False}.get(value, value)
    if name in schema.INTEGERS and isinstance(value, float) and value.is_integer():
        return int(value)
    return value


def _traces(directory: Path, stored: set[str], files: list[Path]) -> list[tuple[str, dict]]:
    out = []
    for path in sorted(directory.glob("*.json")) if directory.is_dir() else []:
        files.append(path)
        if path.stem not in stored:
            continue
        try:
            raw = json.loads(path.read_text(encoding="utf-8"))
        except (OSError, ValueError):
            continue
        if isinstance(raw, dict) and all(isinstance(raw.get(k), list) for k in ("t", "eta")):
            out.append((path.stem, raw))
    if directory.is_dir():
        files.append(directory)
    return out
