"""The outcome of a fit of the paper's readings, recomputed from the stored runs of its output
directory (the fit's manifest names every run): per table, every combination's score on the
fit seeds, and the tables' readings, the closest and the closest realizable combination on the
held-out confirm seeds, with their per-value ratios (the scores: `workbench.study.fit_score`).
"""

from __future__ import annotations

from typing import Any

import pandas as pd

from workbench.report.tables import Results
from workbench.study.fit import confirm_name
from workbench.study.fit_readings import describe, unrealizable
from workbench.study.fit_score import scores

FIT_SECTION = "fit"
WHICH = {
    "default": "the tables' readings",
    "best": "closest",
    "realizable": "closest realizable",
}


def fit_meta(res: Results) -> dict[str, Any] | None:
    """The meta of the manifest's fit study, or None."""
    study = next((s for s in res.manifest.get("studies", []) if s["section"] == FIT_SECTION), None)
    return None if study is None else study.get("meta")


def experiment_runs(res: Results, names: list[str]) -> pd.DataFrame:
    """One row per stored run of the named experiments' cells, with trial and paper key."""
    exps = [e for e in (res.experiment(n) for n in names) if e is not None]
    cells = [c for e in exps for c in e["cells"]]
    owners = [e["name"] for e in exps for _ in e["cells"]]
    runs = res.runs_of_cells(cells)
    if not len(runs):
        return pd.DataFrame()
    runs = runs.copy()
    runs["trial"] = [owners[i] for i in runs["cell"]]
    for col, label in (("controller", "controller"), ("noise_case", "case"), ("ensemble_N", "N")):
        runs[col] = [cells[i]["labels"][label] for i in runs["cell"]]
    return runs


def _oracle(table: dict[str, Any]) -> set[str]:
    return {
        t for t, c in zip(table["trials"], table["combinations"], strict=True) if unrealizable(c)
    }


def grid_scores(res: Results, table: dict[str, Any]) -> pd.DataFrame:
    """Every (combination, window) of a table on the fit seeds, closest first, with the
    combination's readings as text."""
    runs = experiment_runs(res, table["trials"])
    if runs.empty:
        return pd.DataFrame()
    ranked, _ = scores(runs, res.paper, table["table"], tuple(table["windows"]), _oracle(table))
    combos = dict(zip(table["trials"], table["combinations"], strict=True))
    default = dict(zip(table["trials"], table["combinations"], strict=True))[table["trials"][0]]
    ranked.insert(1, "readings", [describe(combos[t], default) for t in ranked["trial"]])
    return ranked


def confirmed(res: Results, meta: dict[str, Any], table: dict[str, Any]) -> list[dict[str, Any]]:
    """The tables' readings, the closest and the closest realizable combination on the
    held-out seeds: distance, reproduce counts and the per-value ratios (on the window chosen
    with the combination on the fit seeds)."""
    out = []
    chosen = meta.get("chosen", {}).get(table["table"], {})
    default = table["combinations"][0]
    for which, choice in chosen.items():
        name = confirm_name(table["table"], which)
        runs = experiment_runs(res, [name])
        if runs.empty:
            continue
        combo = choice["combination"]
        oracle = {name} if unrealizable(combo) else set()
        ranked, ratios = scores(runs, res.paper, table["table"], (choice["window"],), oracle)
        row = ranked.iloc[0].to_dict()
        out.append(
            {
                **row,
                "which": which,
                "fit_trial": choice["trial"],
                "what": WHICH.get(which, which),
                "combination": combo,
                "readings": describe(combo, default),
                "oracle": unrealizable(combo),
                "seeds": int(runs.groupby("cell").size().max()),
                "steady_start": steady_start(res, name),
                "runs": len(runs),
                "ratios": ratios,
            }
        )
    return out


def steady_start(res: Results, name: str) -> float:
    """The steady window's start of an experiment's cells (the scenario's steady_start)."""
    exp = res.experiment(name)
    cells = exp["cells"] if exp else []
    return float(cells[0]["steady_start"]) if cells else float("nan")


def value_effects(grid: pd.DataFrame, table: dict[str, Any]) -> pd.DataFrame:
    """Per reading (and parameter, and the window) and value: the smallest distance of any
    combination with that value, on the fit seeds; `spread` is the reading's range of those
    (how much the best reachable distance depends on it: a simple importance, 0 when the
    reading cannot move the fit; infinite when some value never gives a finite distance)."""
    if grid.empty:
        return pd.DataFrame()
    combos = dict(zip(table["trials"], table["combinations"], strict=True))
    frame = grid[["trial", "window", "distance"]].copy()
    names = list(table["choices"])
    for name in names:
        frame[name] = [combos[t][name] for t in frame["trial"]]
    rows = []
    for name in [*names, "window"]:
        order = table["windows"] if name == "window" else table["choices"][name]
        best = frame.groupby(name, sort=False)["distance"].min().reindex(order)
        finite = best[best < float("inf")]
        spread = float(best.max() - best.min()) if len(finite) == len(best) else float("inf")
        for value, d in best.items():
            rows.append(
                {"reading": name, "value": value, "best distance": float(d), "spread": spread}
            )
    return pd.DataFrame(rows)
