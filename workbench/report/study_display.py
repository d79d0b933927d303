"""The study's summary as tables a reader can take in: one headline column per chosen metric
(the combined 3-D RMS standing for its three axes), the best value of each column marked
within its scenario and sweep point (lower or higher is better, as the metric declares), units
in the headers, swept values written as what they mean, and every per-axis column in a folded
table beside it. With one seed per cell the headers say no interval instead of `[95% CI]`.

Reads the numeric summary table (`study_tables.summary_table`) only; nothing is recomputed.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
import pandas as pd

from workbench.report import sweep_text
from workbench.report.blocks import ci, fmt

BEST = " ★"  # marks the best value of a column among the controllers of one scenario and point
HEADLINE_ROWS = 40  # the headline table stays open up to this many rows


@dataclass(frozen=True)
class Column:
    """One metric column of the summary: its run-row name, unit and better direction."""

    name: str
    unit: str = ""
    lower_is_better: bool = True

    def head(self, interval: bool) -> str:
        u = f" ({self.unit})" if self.unit else ""
        return f"{self.name}{u}" + (", mean [95% CI]" if interval else ", mean")


def headline(columns: list[Column]) -> list[Column]:
    """The columns of the open table: a per-axis RMS column set gives way to its combined
    3-D column when the table has it; every other column stays."""
    names = {c.name for c in columns}
    out = []
    for c in columns:
        stem, _, axis = c.name.rpartition("_")
        if axis in sweep_text.COMPONENTS and f"{stem}_3d" in names:
            continue
        out.append(c)
    return out


def best_marks(table: pd.DataFrame, columns: list[Column], group: list[str]) -> set:
    """{(row index, column name)} of the best mean per column within each group of rows
    (the same scenario and sweep point); ties all marked; a group of one row marks nothing."""
    marks: set[tuple[int, str]] = set()
    if table.empty:
        return marks
    keys = table[group].astype(str).agg("\x1f".join, axis=1) if group else pd.Series(0, table.index)
    owner = pd.factorize(keys)[0]
    for c in columns:  # one grouped pass per column, not one per group
        values = table[f"{c.name}_mean"].to_numpy(float)
        finite = np.isfinite(values)
        if finite.sum() < 2:
            continue
        kept = pd.Series(values[finite])
        by = owner[finite]
        grouped = kept.groupby(by)
        best = grouped.transform("min") if c.lower_is_better else grouped.transform("max")
        counted = grouped.transform("size").to_numpy()
        hit = (kept.to_numpy() == best.to_numpy()) & (counted >= 2)
        index = table.index[finite]
        marks.update((int(i), c.name) for i in index[hit])
    return marks


def cell_text(row: pd.Series, c: Column, marked: bool) -> str:
    reason = row.get(f"{c.name}_reason")
    if isinstance(reason, str) and reason:
        return reason
    text = ci(row[f"{c.name}_mean"], row[f"{c.name}_lo"], row[f"{c.name}_hi"])
    return text + (BEST if marked else "")


def label_heads(study: dict[str, Any], labels: list[str]) -> list[str]:
    """Label column headers: a swept field with its component and unit ('current y (m/s)')."""
    sweeps = {s["field"]: s["values"] for s in study["meta"]["sweeps"]}
    return [sweep_text.axis_label(k, sweeps[k]) if k in sweeps else k for k in labels]


def label_cells(study: dict[str, Any], labels: list[str], row: pd.Series) -> list[str]:
    return labeler(study, labels)(row)


def labeler(study: dict[str, Any], labels: list[str]) -> Callable[[pd.Series], list[str]]:
    """`label_cells` for many rows: each sweep's values looked up by their text and number
    once, so a table of many cells costs one lookup per label, not a scan of the sweep."""
    sweeps = {s["field"]: s["values"] for s in study["meta"]["sweeps"]}
    found = {k: _SweepValues(sweeps[k]) for k in labels if k in sweeps}

    def cells(row: pd.Series) -> list[str]:
        out = []
        for k in labels:
            if k in found:
                out.append(sweep_text.tick_text(k, sweeps[k], found[k].value_of(row[k])))
            else:
                out.append(fmt(row[k]))
        return out

    return cells


class _SweepValues:
    """The sweep value a table cell holds ("0.0, 0.25, 0.0" back to [0.0, 0.25, 0.0]): the
    first value whose text is the cell's, or that equals it as a number."""

    def __init__(self, values: list[Any]) -> None:
        self.values = values
        self.by_text: dict[str, int] = {}
        self.by_number: dict[float, int] = {}
        for i, v in enumerate(values):
            text = ", ".join(map(str, v)) if isinstance(v, list) else v
            self.by_text.setdefault(str(text), i)
            if isinstance(v, (int, float)):
                self.by_number.setdefault(float(v), i)

    def value_of(self, shown: Any) -> Any:
        hits = [self.by_text.get(str(shown))]
        number = _number(shown)
        if number is not None and number == number:  # NaN equals no value
            hits.append(self.by_number.get(number))
        first = min((i for i in hits if i is not None), default=None)
        return shown if first is None else self.values[first]


def _number(value: Any) -> float | None:
    try:
        return float(value)
    except (TypeError, ValueError):
        return None


def summary_tables(
    table: pd.DataFrame, study: dict[str, Any], labels: list[str], columns: list[Column]
) -> tuple[tuple[list[str], list[list[str]]], tuple[list[str], list[list[str]]], str]:
    """(headline head and rows, every column's head and rows, the note under them)."""
    interval = len(study["meta"]["seeds"]) >= 2
    group = [k for k in labels if k != "controller"]
    top = headline(columns)
    marks = best_marks(table, columns, group)
    heads = label_heads(study, labels)

    def build(cols: list[Column]) -> tuple[list[str], list[list[str]]]:
        head = [*heads, *(c.head(interval) for c in cols), "runs"]
        label = labeler(study, labels)
        # plain dicts, not iterrows' Series: one cheap row per cell of a big sweep
        records = table.to_dict("records")
        rows = [
            label(r)
            + [cell_text(r, c, (int(i), c.name) in marks) for c in cols]
            + [str(r["status"])]
            for i, r in zip(table.index, records, strict=True)
        ]
        return head, rows

    higher = [c.name for c in columns if not c.lower_is_better]
    direction = (
        f"higher is better for {', '.join(higher)}, lower for the others"
        if higher
        else "lower is better"
    )
    note = (
        f"{BEST.strip()} best mean of its column among the controllers of one scenario"
        + (" and sweep point" if study["meta"]["sweeps"] else "")
        + f" ({direction})."
    )
    return build(top), build(columns), note
