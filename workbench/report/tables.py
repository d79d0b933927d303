"""Tables from raw runs: mean and 95% t-interval over seeds, the paper's value, ours/paper.

Everything here is computed from the report's runs and manifest in the results database
(`data/results.sqlite`, a `Results`), so `python -m workbench report` rebuilds every number
without simulating. Failed and diverged runs
are never averaged: they are counted per cell and listed; a cell with no successful run shows
its status instead of a number. Compute times (Tables 4 and 8, the MPC claim) are not in the
runs but in the timing document, the serial timing pass: workbench.report.timing builds those.
"""

from __future__ import annotations

import math
from functools import cached_property
from importlib import resources
from typing import Any

import numpy as np
import pandas as pd

from workbench.report import intervals
from workbench.study.results import ResultStore

AXES = ("x", "y", "z")
AGREE_LOW, AGREE_HIGH = 0.8, 1.25  # "reproduces": ours/paper inside this band


def paper_tables() -> pd.DataFrame:
    """The paper's Tables 3, 4, 5, 7, 8 as data (a copy shipped in the package)."""
    with resources.files("workbench").joinpath("data/paper_tables.csv").open() as fh:
        return pd.read_csv(fh)


def paper_claims() -> pd.DataFrame:
    """The abstract's headline numbers (claim, low, high, unit, source)."""
    with resources.files("workbench").joinpath("data/paper_claims.csv").open() as fh:
        return pd.read_csv(fh)


def t_interval(values: Any, level: float = 0.95) -> tuple[float, float, float]:
    """Mean and the two-sided t-interval of the mean (NaN bounds for fewer than 2 values)."""
    return intervals.linear_t_interval(values, level)


def agrees(paper: float, mean: float) -> bool | None:
    """Does our value reproduce the paper's (ours/paper within the band)? None if either is
    missing. A wide CI that happens to contain the paper's value is not counted as agreement."""
    if not (np.isfinite(paper) and np.isfinite(mean)) or paper == 0:
        return None
    return bool(AGREE_LOW <= mean / paper <= AGREE_HIGH)


class Results:
    """The runs of one compare, addressed by experiment and cell (as in the manifest)."""

    def __init__(self, manifest: dict[str, Any], runs: pd.DataFrame, store: ResultStore | None):
        self.manifest = manifest
        self.runs = runs.set_index("run_id", drop=False) if len(runs) else runs
        self.store = store

    @classmethod
    def load(cls, out_dir: Any) -> Results:
        """The report's manifest and runs from OUT/data/results.sqlite (read only)."""
        store = ResultStore(out_dir, readonly=True)
        return cls(store.read_manifest(), store.read_runs_table(), store)

    def experiments(self, part: str | None = None) -> list[dict[str, Any]]:
        """The manifest's experiments, or those shown in one part of a section."""
        exps = self.manifest.get("experiments", [])
        return [e for e in exps if part is None or part_of(e) == part]

    def study_experiments(self, study: dict[str, Any], part: str | None = None) -> list[dict]:
        """The experiments of one study (in its order), or those of one part of its section:
        a renderer draws its own study, never every experiment of the manifest."""
        names = study.get("experiments")
        if names is None:  # a manifest written before studies listed their experiments
            return self.experiments(part)
        by_name = {e["name"]: e for e in self.experiments(part)}
        return [by_name[n] for n in names if n in by_name]

    def experiment(self, name: str) -> dict[str, Any] | None:
        return next((e for e in self.experiments() if e["name"] == name), None)

    def cell_runs(self, cell: dict[str, Any]) -> pd.DataFrame:
        """The cell's rows in seed order (missing runs are absent)."""
        ids = [r for r in cell["run_ids"] if len(self.runs) and r in self.runs.index]
        return self.runs.loc[ids] if ids else pd.DataFrame(columns=self.runs.columns)

    def runs_of_cells(self, cells: list[dict[str, Any]]) -> pd.DataFrame:
        """The stored runs of many cells at once: one row per (cell, run), column `cell` the
        cell's position in `cells`, each cell's rows in its seed order (as `cell_runs`)."""
        ids = [rid for c in cells for rid in c["run_ids"]]
        owner = np.repeat(np.arange(len(cells)), [len(c["run_ids"]) for c in cells])
        keys = pd.DataFrame({"cell": owner, "run_id": pd.Series(ids, dtype=object)})
        if not len(self.runs):
            return keys.iloc[:0]
        runs = self.runs.reset_index(drop=True)
        runs["run_id"] = runs["run_id"].astype(object)
        return keys.merge(runs, on="run_id", how="inner", sort=False)

    def trace(self, cell: dict[str, Any]) -> dict[str, Any] | None:
        rid = cell.get("trace_run_id")
        return None if rid is None or self.store is None else self.store.load_trace(rid)

    @cached_property
    def paper(self) -> pd.DataFrame:
        return paper_tables()

    @cached_property
    def timing(self) -> dict[str, Any] | None:
        """The timing document of this compare (workbench.study.timing), or None when absent or
        written by other code than these runs (a stale pass is never shown)."""
        doc = self.store.read_timing() if self.store is not None else None
        version = self.manifest.get("settings", {}).get("code_version")
        if doc is None or doc.get("meta", {}).get("code_version") != version:
            return None
        return doc


def paper_value(paper: pd.DataFrame, key: dict[str, Any] | None, axis: str | None) -> float:
    """The paper's number for a cell (and axis), NaN if it has none."""
    if not key:
        return math.nan
    sel = paper["table"] == key["table"]
    sel &= paper["controller"] == key["controller"]
    for col, name in (("noise_case", "noise_case"), ("ensemble_N", "ensemble_N")):
        want = key.get(name)
        sel &= paper[col].isna() if want is None else paper[col] == want
    if axis is not None:
        sel &= paper["axis"] == axis
    vals = paper.loc[sel, "value"]
    return float(vals.iloc[0]) if len(vals) and pd.notna(vals.iloc[0]) else math.nan


# --- per-cell status ------------------------------------------------------------------------------


def cell_status(cell: dict[str, Any], runs: pd.DataFrame) -> dict[str, Any]:
    """Counts of ok / failed / diverged / missing runs and a one-line summary."""
    n = len(cell["seeds"])
    if cell.get("unavailable"):
        return {"n": n, "ok": 0, "failed": 0, "diverged": 0, "missing": 0, "summary": "unavailable"}
    status = runs["status"] if len(runs) else pd.Series([], dtype=object)
    ok = int((status == "ok").sum())
    failed = int((status == "failed").sum())
    diverged = int((status == "diverged").sum())
    missing = n - len(runs)
    parts = [f"{ok}/{n} ok"]
    if failed:
        parts.append(f"{failed} failed")
    if diverged:
        times = runs.loc[status == "diverged", "fail_time"].astype(float)
        parts.append(f"{diverged} diverged (t = {_span(times)} s)")
    if missing:
        parts.append(f"{missing} missing")
    return {
        "n": n,
        "ok": ok,
        "failed": failed,
        "diverged": diverged,
        "missing": missing,
        "summary": "; ".join(parts),
    }


def _span(values: pd.Series) -> str:
    v = values.dropna()
    if v.empty:
        return "?"
    lo, hi = float(v.min()), float(v.max())
    return f"{lo:.3g}" if lo == hi else f"{lo:.3g}-{hi:.3g}"


def _no_value(st: dict[str, Any]) -> str:
    """What a cell without a successful run shows instead of a number."""
    if st["summary"] == "unavailable":
        return "unavailable"
    if st["diverged"] and not st["failed"]:
        return "diverged"
    if st["failed"] and not st["diverged"]:
        return "failed"
    return "no successful run" if st["n"] else "no runs"


def _ok(runs: pd.DataFrame) -> pd.DataFrame:
    return runs[runs["status"] == "ok"] if len(runs) else runs


def _info_sum(runs: pd.DataFrame, column: str) -> float:
    return float(runs[column].fillna(0).sum()) if column in runs else math.nan


# --- table builders (numeric DataFrames; formatting is the report's job) ----------------------


def rms_table(res: Results, exp: dict[str, Any]) -> pd.DataFrame:
    """One row per (cell, axis): whole-run and steady-state RMS with CIs, paper, ratios."""
    rows = []
    for ci, cell in enumerate(exp["cells"]):
        runs = res.cell_runs(cell)
        st = cell_status(cell, runs)
        ok = _ok(runs)
        oracle = _flag(ok, "used_oracle")
        nominal = _flag(ok, "used_nominal_model")
        for axis in AXES:
            row: dict[str, Any] = {"cell": ci, **cell["labels"], "axis": axis}
            paper = paper_value(res.paper, cell["paper"], axis)
            for kind in ("whole", "steady"):
                col = f"rms_{kind}_{axis}"
                mean, lo, hi = intervals.mean_interval(ok[col]) if len(ok) else (math.nan,) * 3
                row.update({f"{kind}_mean": mean, f"{kind}_lo": lo, f"{kind}_hi": hi})
                values = ok[col].astype(float) if len(ok) else pd.Series([], dtype=float)
                row[f"{kind}_min"] = float(values.min()) if values.notna().any() else math.nan
                row[f"{kind}_max"] = float(values.max()) if values.notna().any() else math.nan
                row[f"ratio_{kind}"] = mean / paper if np.isfinite(paper) and paper else math.nan
                row[f"agree_{kind}"] = agrees(paper, mean)
            row["paper"] = paper
            row.update(_status_cols(st, cell))
            row["solver_failures"] = _info_sum(runs, "info_solver_failures")
            row["oracle"] = oracle
            row["nominal_model"] = nominal
            rows.append(row)
    return pd.DataFrame(rows)


def _flag(ok: pd.DataFrame, column: str) -> bool:
    """Did any successful run of the cell use it (oracle, nominal model)? False if unrecorded."""
    if not len(ok) or column not in ok:
        return False
    return bool(ok[column].astype(str).isin(["True", "true"]).any())


def _status_cols(st: dict[str, Any], cell: dict[str, Any]) -> dict[str, Any]:
    return {
        "runs": st["n"],
        "ok": st["ok"],
        "failed": st["failed"],
        "diverged": st["diverged"],
        "status": st["summary"],
        "no_value": _no_value(st) if st["ok"] == 0 else "",
        "steady_from_s": cell["steady_start"],
        "scenario_digest": cell["scenario_digest"],
    }


# --- failures -------------------------------------------------------------------------------------


def failures(res: Results) -> pd.DataFrame:
    """Every run that did not finish ok, once (runs are shared by experiments), with where."""
    used: dict[str, list[str]] = {}
    for exp in res.experiments():
        for cell in exp["cells"]:
            for rid in cell["run_ids"]:
                used.setdefault(rid, []).append(exp["name"])
    if not len(res.runs):
        return pd.DataFrame()
    bad = res.runs[res.runs["status"] != "ok"]
    rows = []
    for rid, r in bad.iterrows():
        rows.append(
            {
                "experiments": ", ".join(sorted(set(used.get(rid, [])))),
                "controller": r["label"],
                "scenario": r["scenario"],
                "seed": int(r["seed"]),
                "status": r["status"],
                "time_s": r.get("fail_time"),
                "reason": r.get("reason", ""),
            }
        )
    frame = pd.DataFrame(rows)
    if not frame.empty:
        frame = frame.sort_values(["experiments", "controller", "scenario", "seed"])
    return frame.reset_index(drop=True)


def unavailable_cells(res: Results) -> list[tuple[str, str, str]]:
    """(experiment, controller label, reason) for cells that could not run at all."""
    out = []
    for exp in res.experiments():
        seen = set()
        for cell in exp["cells"]:
            if cell.get("unavailable") and cell["label"] not in seen:
                seen.add(cell["label"])
                out.append((exp["name"], cell["label"], cell["unavailable"]))
    return out


# --- headline claims ------------------------------------------------------------------------------


def _paired(a: pd.DataFrame, b: pd.DataFrame, col_a: str, col_b: str) -> np.ndarray:
    """Per-seed 1 - a/b over the seeds where both runs are ok (common random numbers)."""
    a = _ok(a).set_index("seed")[col_a]
    b = _ok(b).set_index("seed")[col_b]
    seeds = sorted(set(a.index) & set(b.index))
    if not seeds:
        return np.array([])
    return 1.0 - a.loc[seeds].to_numpy(float) / b.loc[seeds].to_numpy(float)


def spec_option(options: dict[str, Any], key: str) -> Any:
    """A spec's option `key`: its own, or its estimator's (estimator_options), so a cell is
    found both in results that name n_ensemble flat (older) and in estimator_options."""
    if key in options:
        return options[key]
    inner = options.get("estimator_options")
    return inner.get(key) if isinstance(inner, dict) else None


def spec_has(spec: dict[str, Any], name: str, options: dict[str, Any]) -> bool:
    """Is the spec `name` with (at least) these options (own or its estimator's)?"""
    opts = spec["options"]
    return spec["name"] == name and all(spec_option(opts, k) == v for k, v in options.items())


def _spec_cells(exp: dict[str, Any], name: str, **options: Any) -> dict[int, dict[str, Any]]:
    """case -> cell for the built-in spec `name` whose options include `options`."""
    out = {}
    for c in exp["cells"]:
        if spec_has(c["spec"], name, options):
            out.setdefault(c["labels"].get("case"), c)
    return out


def claim_tdc(res: Results) -> pd.DataFrame:
    """'Outperforms TDC in RMS by 72.1-97.4%': 1 - RMS(EnKF-TDE)/RMS(TDC) per case and axis,
    paired per seed, with CIs; the paper's own Table 5 ratio beside it."""
    exp = res.experiment("table5")
    if exp is None:
        return pd.DataFrame()
    enkf = _spec_cells(exp, "enkf_tde", n_ensemble=100)
    tdc = _spec_cells(exp, "tdc", estimator="raw")
    rows = []
    for case in sorted(set(enkf) & set(tdc)):
        a, b = res.cell_runs(enkf[case]), res.cell_runs(tdc[case])
        for axis in AXES:
            row: dict[str, Any] = {"case": case, "axis": axis}
            for kind in ("whole", "steady"):
                col = f"rms_{kind}_{axis}"
                imp = _paired(a, b, col, col) * 100
                mean, lo, hi = t_interval(imp)
                row.update({f"{kind}_mean": mean, f"{kind}_lo": lo, f"{kind}_hi": hi})
                row[f"{kind}_pairs"] = len(imp)
            pe = paper_value(res.paper, enkf[case]["paper"], axis)
            pt = paper_value(res.paper, tdc[case]["paper"], axis)
            row["paper_table"] = (1 - pe / pt) * 100 if np.isfinite(pe) and pt else math.nan
            rows.append(row)
    return pd.DataFrame(rows)


# --- reproduction verdicts ------------------------------------------------------------------------


def verdicts(table: pd.DataFrame, group: str) -> pd.DataFrame:
    """Per group (e.g. controller): how many (case, axis) paper values each RMS reproduces."""
    if table is None or table.empty or "paper" not in table:
        return pd.DataFrame()
    rows = []
    for name, g in table.groupby(group, sort=False):
        with_paper = g[np.isfinite(g["paper"].astype(float))]
        if with_paper.empty:
            continue
        row: dict[str, Any] = {group: name, "paper values": len(with_paper)}
        for kind in ("whole", "steady"):
            flags = with_paper[f"agree_{kind}"]
            row[f"{kind} reproduces"] = int((flags == True).sum())  # noqa: E712 - object column
            ratios = with_paper[f"ratio_{kind}"].astype(float)
            ratios = ratios[np.isfinite(ratios)]
            row[f"{kind} ratio range"] = (
                f"{ratios.min():.3g}-{ratios.max():.3g}" if len(ratios) else "-"
            )
        row["no value (failed/diverged)"] = int((with_paper["no_value"] != "").sum())
        rows.append(row)
    return pd.DataFrame(rows)


def part_of(exp: dict[str, Any]) -> str:
    """Which part of its study's section shows an experiment (older manifests said section)."""
    return str(exp.get("part", exp.get("section", "paper")))
