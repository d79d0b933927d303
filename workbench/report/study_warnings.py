"""Warnings at the top of a study report, computed from its runs, each saying what to change:
a controller at the thrust limit on more than half the steps, runs that diverged or failed,
a controller no better than holding zero force, intervals too wide to rank, and errors at the
noise floor (every controller within the others' intervals)."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pandas as pd

from workbench.report import verdict as vd
from workbench.report import verdict_stats as vs
from workbench.report.intervals import log_t_interval, paired_log_ratio
from workbench.report.tables import Results
from workbench.study import metric_registry

SATURATED = 0.5  # share of steps at the limit above which a controller is "saturated"
MATTERS = math.log(1.05)  # a ratio 5 % or more from 1 is a difference worth resolving
NO_BETTER = 0.95  # a ratio to holding zero force from here up: within 5 % of it, or worse
ZERO_FORCE_METRIC = metric_registry.BUILTINS["rms_whole_3d"]  # derived from every run row


def _where(study: dict[str, Any], g: dict[str, int]) -> str:
    meta = study["meta"]
    parts = [meta["scenarios"][g["scenario"]]] if len(meta["scenarios"]) > 1 else []
    point = vd.point_text(study, g["point"])
    if point:
        parts.append(point)
    return ", ".join(parts)


def _cell_runs(res: Results, study: dict[str, Any]) -> list[tuple[dict, dict, pd.DataFrame]]:
    """(cell, grid entry, the cell's runs in seed order) per cell: one merge for all cells,
    split by cell once (not one lookup of the runs table per cell)."""
    from workbench.report.study_tables import study_cells

    pairs = study_cells(res, study)
    runs = res.runs_of_cells([c for c, _ in pairs])
    by_cell = dict(tuple(runs.groupby("cell", sort=False))) if len(runs) else {}
    empty = runs.iloc[:0]
    return [(c, g, by_cell.get(i, empty)) for i, (c, g) in enumerate(pairs)]


def saturation(res: Results, study: dict[str, Any]) -> list[str]:
    """Per controller whose runs sat at the limit on more than half the steps in some cell."""
    meta = study["meta"]
    per: dict[int, list[tuple[float, str]]] = {}
    n_cells: dict[int, int] = {}
    for _cell, g, runs in _cell_runs(res, study):
        n_cells[g["controller"]] = n_cells.get(g["controller"], 0) + 1
        if not len(runs) or "saturation" not in runs:
            continue
        share = runs["saturation"].to_numpy(float)
        share = share[np.isfinite(share)]
        if len(share) and share.mean() > SATURATED:
            per.setdefault(g["controller"], []).append((float(share.mean()), _where(study, g)))
    out = []
    for k, hits in sorted(per.items()):
        shares = [s for s, _ in hits]
        span = f"{min(shares):.0%}" if len(hits) == 1 else f"{min(shares):.0%}-{max(shares):.0%}"
        places = [w for _, w in hits if w]
        where = f" ({'; '.join(places[:4])}{'; ...' if len(places) > 4 else ''})" if places else ""
        out.append(
            f"{meta['controllers'][k]} was at the thrust limit on {span} of the steps (mean over "
            f"the seeds) in {len(hits)} of {n_cells[k]} cells{where}: the study measures "
            "saturation more than the law. Lower the noise or the reference speed, or raise "
            "tau_max."
        )
    return out


def unfinished(res: Results, study: dict[str, Any]) -> list[str]:
    """How many runs diverged or failed, and where (controller, cell, seeds)."""
    from workbench.report.study_tables import study_cells

    meta = study["meta"]
    pairs = study_cells(res, study)
    runs = res.runs_of_cells([c for c, _ in pairs])
    out = []
    for status, change in (
        ("diverged", "a smaller sampling time T, less noise, a lower reference speed or a "
                     "shorter run; or check its gains"),
        ("failed", "the reasons in the Failures section; check the controller with "
                   "python -m workbench check-controller"),
    ):  # fmt: skip
        places, total = [], 0
        for k, seeds_of in _runs_with_status(runs, status).items():
            total += len(seeds_of)
            seeds = ", ".join(map(str, seeds_of[:6]))
            more = ", ..." if len(seeds_of) > 6 else ""
            g = pairs[k][1]
            at = _where(study, g)
            places.append(
                f"{meta['controllers'][g['controller']]}{' at ' + at if at else ''} "
                f"(seeds {seeds}{more})"
            )
        if total:
            listed = "; ".join(places[:5]) + ("; ..." if len(places) > 5 else "")
            out.append(f"{total} runs {status}: {listed}. See {change}.")
    return out


def _runs_with_status(runs: pd.DataFrame, status: str) -> dict[int, list[int]]:
    """Per cell (in cell order) the seeds of its runs with this status, in seed order."""
    out: dict[int, list[int]] = {}
    if not len(runs):
        return out
    hit = runs["status"].to_numpy(object) == status
    cells, seeds = runs["cell"].to_numpy(int)[hit], runs["seed"].to_numpy()[hit]
    for k in np.argsort(cells, kind="stable"):
        out.setdefault(int(cells[k]), []).append(int(seeds[k]))
    return out


def too_wide(table: pd.DataFrame, seeds: int) -> list[str]:
    """One warning for every metric with comparisons whose ratio is 5 % or more from 1 yet
    not clear, with the most seeds the power estimate asks for among them."""
    if seeds < 2:
        return [
            "One seed per cell: no interval and no test, nothing can be ranked. Run at least "
            "5 seeds (seeds = 5 in the study file)."
        ]
    if table.empty:
        return []
    ratios = table[table["scale"] == "ratio"]
    unclear = ratios[
        (ratios["verdict"] == "no clear difference") & (ratios["effect"].abs() >= MATTERS)
    ]
    if not len(unclear):
        return []
    counts = "; ".join(
        f"{g['title'].iloc[0]} {len(g)} of {int((ratios['metric'] == m).sum())}"
        for m, g in unclear.groupby("metric", sort=False)
    )
    need = unclear["seeds_needed"].dropna()
    if len(need) and int(need.max()) > vs.MAX_SEEDS_NEEDED:
        more = f"more than {vs.MAX_SEEDS_NEEDED} seeds by the power estimate"
    elif len(need):
        more = f"about {int(need.max())} seeds by the power estimate"
    else:
        more = "more seeds"
    widest = unclear.loc[(np.log(unclear["hi"]) - np.log(unclear["lo"])).idxmax()]
    return [
        f"Intervals too wide to rank: comparisons that differ from the baseline by 5 % or more "
        f"without a clear verdict ({counts}; widest: {widest['controller']} on "
        f"{widest['title']}, {vd.estimate_text(widest)}). Run {more}, or lower the noise."
    ]


def noise_floor(res: Results, study: dict[str, Any]) -> list[str]:
    """Per position-error metric (positive, in m): the cells (scenario, sweep point) where
    every controller's 95 % interval overlaps every other's (max of the lower bounds <= min of
    the upper bounds)."""
    from workbench.report.study_tables import study_cells, study_data

    meta = study["meta"]
    if len(meta["controllers"]) < 2:  # one controller: nothing to overlap, nothing to group
        return []
    runs = study_data(res, study).runs
    grid = [g for _, g in study_cells(res, study)]
    groups: dict[tuple[int, int], list[pd.DataFrame]] = {}
    ok = runs[runs["status"] == "ok"] if len(runs) else runs
    by_cell = dict(tuple(ok.groupby("cell"))) if len(ok) else {}
    for i, g in enumerate(grid):
        groups.setdefault((g["point"], g["scenario"]), []).append(by_cell.get(i, ok.iloc[:0]))
    out: list[str] = []
    position = [m for m in vd.verdict_metrics(res, study) if m.positive and m.unit == "m"]
    found = []
    for metric in position:
        hits, judged = [], 0
        for (point, scen), cells in groups.items():
            bounds = [log_t_interval(vd.metric_values(c, metric))[1:] for c in cells]
            if len(bounds) < 2 or not all(math.isfinite(lo) for lo, _ in bounds):
                continue
            judged += 1
            if max(lo for lo, _ in bounds) <= min(hi for _, hi in bounds):
                hits.append(_where(study, {"point": point, "scenario": scen}))
        if hits:
            places = [h for h in hits if h]
            where = f": {'; '.join(places[:3])}{'; ...' if len(places) > 3 else ''}"
            found.append(f"{vd.metric_title(metric)} in {len(hits)} of {judged} cells"
                         f"{where if places else ''}")  # fmt: skip
    if found:
        out.append(
            f"Errors at the noise floor on {', '.join(found)}: every controller is within the "
            "others' 95 % intervals, so the noise, not the law, sets the error. Lower the "
            "measurement noise, run longer, or track a more demanding reference."
        )
    return out


def zero_force(res: Results, study: dict[str, Any]) -> list[str]:
    """Controllers whose RMS error is no better than holding zero force (the hidden reference
    runs, `meta.references`), per cell: a paired ratio (geometric mean over the shared seeds)
    of NO_BETTER or more."""
    from workbench.report.study_tables import study_cells

    meta = study["meta"]
    refs = {(r["point"], r["scenario"]): r["cell"] for r in meta.get("references", [])}
    exp = res.experiment(meta.get("reference_experiment", ""))
    if not refs or exp is None:
        return []
    pairs = study_cells(res, study)
    ref_cells = sorted({c for c in refs.values() if c < len(exp["cells"])})
    by_seed = _ok_by_seed(res, [c for c, _ in pairs] + [exp["cells"][c] for c in ref_cells])
    theirs_of = {c: by_seed[len(pairs) + i] for i, c in enumerate(ref_cells)}
    hits: dict[int, list[str]] = {}
    for i, (_cell, g) in enumerate(pairs):
        ref_cell = refs.get((g["point"], g["scenario"]))
        if ref_cell is None:
            continue
        mine, theirs = by_seed[i], theirs_of.get(ref_cell, {})
        seeds = [s for s in mine if s in theirs]
        if not seeds:
            continue
        p = paired_log_ratio(
            np.array([mine[s] for s in seeds]), np.array([theirs[s] for s in seeds])
        )
        if math.isfinite(p.estimate) and p.estimate >= NO_BETTER:
            hits.setdefault(g["controller"], []).append(
                f"{_where(study, g) or 'its cell'} {vd.estimate_text(_row(p))}"
            )
    if not hits:
        return []
    each = "; ".join(
        f"{meta['controllers'][k]} ({', '.join(w[:3])}{', ...' if len(w) > 3 else ''})"
        for k, w in sorted(hits.items())
    )
    return [
        f"No better than holding zero force on {ZERO_FORCE_METRIC.name}: {each}. Check the "
        "gains and signs (python -m workbench check-controller), the thrust limit, or whether "
        "the scenario needs control at all."
    ]


def _ok_by_seed(res: Results, cells: list[dict[str, Any]]) -> list[dict[int, float]]:
    """Per cell, its ok runs' ZERO_FORCE_METRIC by seed (the first run of a seed, in seed
    order): one merge and one derived column for all the cells."""
    runs = res.runs_of_cells(cells)
    out: list[dict[int, float]] = [{} for _ in cells]
    if not len(runs):
        return out
    ok = runs[runs["status"] == "ok"].drop_duplicates(["cell", "seed"])
    values = np.asarray(metric_registry.derived_values(ZERO_FORCE_METRIC, ok), float)
    cells_seeds = zip(ok["cell"].tolist(), ok["seed"].tolist(), strict=True)
    for (cell, seed), value in zip(cells_seeds, values.tolist(), strict=True):
        out[cell][seed] = value
    return out


def _row(p: Any) -> pd.Series:
    return pd.Series({"scale": "ratio", "estimate": p.estimate, "lo": p.lo, "hi": p.hi})


def study_warnings(res: Results, study: dict[str, Any], table: pd.DataFrame) -> list[str]:
    """Every warning of the study, in a fixed order (the most basic first)."""
    return [
        *unfinished(res, study),
        *saturation(res, study),
        *zero_force(res, study),
        *too_wide(table, len(study["meta"]["seeds"])),
        *noise_floor(res, study),
    ]
