"""Numeric tables of a researcher's study, from its runs: mean [95% CI] per cell and metric, and
the paired comparison of every controller with the baseline on common random numbers. Every
interval is `workbench.report.intervals`' (one statistic per quantity across the reports).

Cells are addressed by their position in the study grid (`meta.grid`: sweep point, scenario,
controller) and their runs by run id (scenario digest + spec key + seed), never by labels.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
import pandas as pd

from workbench.report import intervals
from workbench.report.grouped import cell_statuses
from workbench.report.tables import Results
from workbench.study import metric_registry, metric_values


def metric_columns(metric: str, metrics: list[metric_registry.Metric] | None = None) -> list[str]:
    """The run-table columns of a metric: per axis (rms_steady_x, ...) or one (effort)."""
    for m in metrics or []:
        if m.name == metric:
            return m.columns()
    return metric_registry.BUILTINS[metric].columns()


def unit(column: str, metrics: list[metric_registry.Metric] | None = None) -> str:
    """The unit of a run-table column of a metric ("" if no metric has it)."""
    for m in [*(metrics or []), *metric_registry.BUILTINS.values()]:
        if column in m.columns():
            return m.unit
    return ""


def study_cells(res: Results, study: dict[str, Any]) -> list[tuple[dict[str, Any], dict]]:
    """(cell, grid entry) pairs of the study's experiment, in grid order."""
    name = study["experiments"][0]
    exp = res.experiment(name)
    if exp is None:
        return []
    return [(exp["cells"][g["cell"]], g) for g in study["meta"]["grid"]]


def label_names(study: dict[str, Any]) -> list[str]:
    return ["scenario", *(s["field"] for s in study["meta"]["sweeps"]), "controller"]


def _ok(runs: pd.DataFrame) -> pd.DataFrame:
    return runs[runs["status"] == "ok"] if len(runs) else runs


@dataclass
class StudyData:
    """A study's accuracy metrics (their shapes known) and its runs with every metric's
    columns: row columns as stored, derived ones computed from them, and a researcher's
    metrics computed from the stored traces; `<column>__reason` says why a run has no value."""

    metrics: list[metric_registry.Metric]
    runs: pd.DataFrame
    cells: list[dict[str, Any]]

    def columns(self) -> list[tuple[metric_registry.Metric, str]]:
        return [(m, c) for m in self.metrics for c in m.columns()]


def reason_column(column: str) -> str:
    return f"{column}__reason"


def study_data(res: Results, study: dict[str, Any]) -> StudyData:
    """`StudyData` of one study of the report, computed once per `Results` (the summary and
    paired tables, the figures and the verdict all read the same values)."""
    cache = res.__dict__.setdefault("_study_data", {})
    key = study.get("name") or study["title"]
    if key not in cache:
        cache[key] = _study_data(res, study)
    return cache[key]


def _study_data(res: Results, study: dict[str, Any]) -> StudyData:
    meta = study["meta"]
    cells = [cell for cell, _ in study_cells(res, study)]
    runs = res.runs_of_cells(cells).copy()
    loaded, broken = metric_registry.study_metrics(meta)
    metrics: list[metric_registry.Metric] = []
    for m in with_combined(loaded):
        if m.source == "timing":
            continue
        if m.name in broken:
            for c in m.columns():
                runs[c] = math.nan
                runs[reason_column(c)] = broken[m.name]
            metrics.append(m)
            continue
        if m.source == "derived":
            runs[m.columns()[0]] = metric_registry.derived_values(m, runs) if len(runs) else []
        elif m.source == "trace":
            m = _trace_metric(res, m, runs, cells)
        for c in m.columns():
            if c not in runs:
                # no run has a value: NaN is stored as no value (an axis that does not move
                # has no overshoot), as is a column that older code did not write
                runs[c] = math.nan
            if reason_column(c) not in runs:
                runs[reason_column(c)] = ""
        metrics.append(m)
    return StudyData(metrics, runs, cells)


def with_combined(metrics: list[metric_registry.Metric]) -> list[metric_registry.Metric]:
    """The chosen metrics with the combined 3-D RMS (`rms_whole_3d`, ...) after each per-axis
    RMS that has one, unless chosen already: one column that stands for the three axes,
    derived from the rows (no re-run)."""
    chosen = {m.name for m in metrics}
    out: list[metric_registry.Metric] = []
    for m in metrics:
        out.append(m)
        combined = metric_registry.BUILTINS.get(f"{m.name}_3d")
        if m.origin == "built-in" and combined is not None and combined.name not in chosen:
            out.append(combined)
            chosen.add(combined.name)
    return out


def _trace_metric(
    res: Results, m: metric_registry.Metric, runs: pd.DataFrame, cells: list[dict[str, Any]]
) -> metric_registry.Metric:
    """Fill the columns of a metric of the stored traces (ok runs only: no other is averaged)."""
    refs = []
    if len(runs):
        ok = runs[runs["status"] == "ok"].drop_duplicates("run_id")
        for _, r in ok.iterrows():
            cell = cells[int(r["cell"])]
            refs.append(
                metric_values.RunRef(
                    str(r["run_id"]),
                    str(r.get("scenario", "")),
                    str(r.get("label", cell["labels"].get("controller", ""))),
                    int(r["seed"]),
                    float(cell.get("steady_start", math.nan)),
                )
            )
    store = res.store
    load = store.load_trace if store is not None else (lambda _rid: None)
    m, values = metric_values.compute(m, refs, load)
    cols = m.columns()
    table = {c: [] for c in cols}
    reasons = []
    for rid in runs["run_id"] if len(runs) else []:
        got, why = values.get(rid, (None, ""))
        for i, c in enumerate(cols):
            table[c].append(math.nan if got is None else float(got[i]))
        reasons.append(why)
    for c in cols:
        runs[c] = table[c]
        runs[reason_column(c)] = reasons
    return m


def accuracy_columns(meta: dict[str, Any]) -> list[str]:
    """The run-row columns of the study's metrics that the accuracy runs measure, as declared
    (a researcher's metric that declares no shape counts as one column here; `study_data`
    knows its shape from its values)."""
    loaded, _ = metric_registry.study_metrics(meta)
    return [c for m in loaded if m.source != "timing" for c in m.columns()]


def _cell_reason(runs: pd.DataFrame, column: str) -> str:
    """Why a cell has no value of a column (`_reason_of` its runs' reasons)."""
    col = reason_column(column)
    if not len(runs) or col not in runs:
        return ""
    return _reason_of(runs[col].to_numpy(object))


def summary_table(res: Results, study: dict[str, Any]) -> pd.DataFrame:
    """One row per cell: labels, identity, run counts, and mean/lo/hi of every metric column
    over the ok runs (`intervals.mean_interval`: on the log scale for a positive metric, the
    same function as the compare report's; for every cell at once, `mean_intervals`), and
    `<column>_reason` when a run of the cell has no value (its reason; the cell then shows
    it instead of a mean)."""
    data = study_data(res, study)
    cells, runs = data.cells, data.runs
    ok = runs[runs["status"] == "ok"] if len(runs) else runs
    statuses = cell_statuses(cells, runs)
    # each cell's ok runs are consecutive, in cell order (`runs_of_cells`): split once per column
    owner = ok["cell"].to_numpy(int) if len(ok) else np.zeros(0, int)
    cuts = np.cumsum(np.bincount(owner, minlength=len(cells)))[:-1]
    per_column = {}
    for m, c in data.columns():
        values = np.split(ok[c].to_numpy(float) if len(ok) else np.zeros(0), cuts)
        why = ok[reason_column(c)].to_numpy(object) if len(ok) else np.zeros(0, object)
        reasons = np.split(why, cuts) if any(why) else None
        whys = [_reason_of(r) for r in reasons] if reasons is not None else [""] * len(cells)
        nan3 = (math.nan, math.nan, math.nan)
        stats = [nan3] * len(cells)
        wanted = [i for i, w in enumerate(whys) if not w and len(values[i])]
        # every cell's interval at once, grouped by size (the numbers of one call per cell)
        got = intervals.mean_intervals([values[i] for i in wanted], m.positive)
        for i, interval in zip(wanted, got, strict=True):
            stats[i] = interval
        per_column[c] = (whys, stats)
    rows = []
    for i, (cell, st) in enumerate(zip(cells, statuses, strict=True)):
        row: dict[str, Any] = {k: _plain(cell["labels"][k]) for k in label_names(study)}
        row.update(
            scenario_digest=cell["scenario_digest"],
            spec_key=cell["spec_key"],
            runs=len(cell["seeds"]),
            ok=st["ok"],
            status=st["summary"],
        )
        for c, (whys, stats) in per_column.items():
            row[f"{c}_mean"], row[f"{c}_lo"], row[f"{c}_hi"] = stats[i]
            row[f"{c}_reason"] = whys[i]
        rows.append(row)
    return pd.DataFrame(rows)


def _reason_of(reasons: np.ndarray) -> str:
    """A cell's reason for a column: its first run's and how many of its runs have one."""
    why = [str(w) for w in reasons if w]
    if not why:
        return ""
    return why[0] if len(why) == len(reasons) else f"{why[0]} ({len(why)} of {len(reasons)} runs)"


def paired_table(res: Results, study: dict[str, Any]) -> pd.DataFrame:
    """Per non-baseline cell and metric column, over the seeds where both it and the baseline
    finished ok (common random numbers): for a positive metric the geometric mean of the
    per-seed ratios cell / baseline with its 95% interval on the log scale
    (`intervals.paired_log_ratio`, the method of every report), for a signed one the mean
    difference cell - baseline (`intervals.paired_difference`); the pairs, how many seeds the
    cell beat the baseline on, and the paired t-test's two-sided p-value."""
    meta = study["meta"]
    data = study_data(res, study)
    cells = study_cells(res, study)
    base = {(g["point"], g["scenario"]): i for i, (_, g) in enumerate(cells) if _is_base(g, meta)}
    pairs = [
        (i, base[(g["point"], g["scenario"])])
        for i, (_, g) in enumerate(cells)
        if not _is_base(g, meta) and (g["point"], g["scenario"]) in base
    ]
    runs = _ok(data.runs)
    wanted = {k for pair in pairs for k in pair}  # only cells that are compared: one pass
    if wanted and len(runs):
        runs = runs[runs["cell"].isin(wanted)].drop_duplicates(["cell", "seed"])
        by_cell = {int(k): g for k, g in runs.groupby("cell", sort=False)}
    else:
        by_cell = {}
    empty = runs.iloc[:0]
    rows = []
    for i, j in pairs:
        cell, partner = cells[i][0], cells[j][0]
        mine, theirs = by_cell.get(i, empty), by_cell.get(j, empty)
        both = (
            mine.merge(theirs, on="seed", how="inner", sort=False, suffixes=("", "__b"))
            if len(mine) and len(theirs)
            else pd.DataFrame()
        )
        for m, c in data.columns():
            why = _cell_reason(mine, c) or _cell_reason(theirs, c)
            a = both[c].to_numpy(float) if len(both) else np.zeros(0)
            b = both[f"{c}__b"].to_numpy(float) if len(both) else np.zeros(0)
            p = intervals.paired(a, b, m.positive, m.lower_is_better)
            nan3 = (math.nan,) * 3
            ratio = (p.estimate, p.lo, p.hi) if m.positive else nan3
            diff = nan3 if m.positive else (p.estimate, p.lo, p.hi)
            row = {k: _plain(cell["labels"][k]) for k in label_names(study)}
            row.update(
                metric=c,
                metric_name=m.name,
                positive=m.positive,
                lower_is_better=m.lower_is_better,
                baseline=meta["baseline"],
                pairs=p.n,
                n_better=p.n_better,
                p_value=p.p_value,
                diff_mean=diff[0],
                diff_lo=diff[1],
                diff_hi=diff[2],
                ratio_mean=ratio[0],
                ratio_lo=ratio[1],
                ratio_hi=ratio[2],
                reason=why,
                scenario_digest=cell["scenario_digest"],
                spec_key=cell["spec_key"],
                baseline_spec_key=partner["spec_key"],
            )
            rows.append(row)
    return pd.DataFrame(rows)


def _is_base(g: dict[str, int], meta: dict[str, Any]) -> bool:
    return g["controller"] == meta["baseline_index"]


def _plain(v: Any) -> Any:
    return ", ".join(map(str, v)) if isinstance(v, list) else v
