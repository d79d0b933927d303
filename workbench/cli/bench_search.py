"""The search benchmark (part of `python -m workbench bench`, section `search`).

Targets (measured here, never in timed tests):
  - tuning TDC's six gains on paper case 1, 100 trials x 20 seeds of 100-s runs: <= 30 s;
  - tuning EnKF-TDE (N = 100) the same way, 50 trials x 10 seeds: <= 90 s;
  - the search's own overhead (its sampler and storage: asking and telling) under 5 % of the
    time the TDC trials' runs take.
Each tune runs as `python -m workbench study` would (one worker per core, the trials' seeds
batched, a round of 2 trials at a time), into a temporary directory, and includes the
held-out confirmation (the best point and the default on 2 held-out seeds of their own).
"""

from __future__ import annotations

import tempfile
import time
from pathlib import Path
from typing import Any

TARGETS = {"tdc_tune_s": 30.0, "enkf_tune_s": 90.0, "overhead_share": 0.05}
PAPER_GAINS = {"kp": (19.0, 8.0, 3.0), "kd": (37.0, 15.0, 4.0)}


def gains_space() -> dict[str, Any]:
    """The six gains, each 0.25x..4x the paper's value on a log scale."""
    space = {}
    for name, values in PAPER_GAINS.items():
        for axis, v in zip("xyz", values, strict=True):
            space[f"scenario.{name}.{axis}"] = {"low": v / 4, "high": v * 4, "log": True}
    return space


def tune_dict(label: str, name: str, options: dict, trials: int, seeds: int) -> dict[str, Any]:
    return {
        "title": f"bench: tune {label}",
        "seeds": seeds,
        "scenario": [{"label": "paper case 1", "name": "paper-case1"}],
        "controller": [{"label": label, "name": name, "options": options}],
        "search": {
            "use": "tune",
            "trials": trials,
            "heldout_seeds": [1000, 1001],
            "per_round": 2,
            "space": {label: gains_space()},
        },
    }


def _one(study: dict[str, Any], quick: bool) -> dict[str, Any]:
    from workbench.study.search.api import run_search

    with tempfile.TemporaryDirectory(prefix="bench-search-") as tmp:
        start = time.perf_counter()
        run = run_search(study, quick=quick, jobs=None, out=Path(tmp) / "out")
        wall = time.perf_counter() - start
    meta = run.study.meta
    trials_s, search_s = float(meta["trials_s"]), float(meta["search_s"])
    return {
        "trials": meta["search"]["trials"],
        "seeds": len(meta["seeds"]),
        "wall_s": wall,
        "trials_s": trials_s,  # the trials' runs (executor), confirmations excluded
        "search_s": search_s,  # the sampler and its storage
        "overhead_share": search_s / trials_s if trials_s > 0 else None,
        "simulated": meta["simulated"],
        "best": meta["controllers"][0]["best"],
    }


def bare_trial_s(quick: bool, repeats: int = 3) -> float:
    """One TDC trial's runs alone: 20 seeds of paper case 1 in one batch, in this process
    (median of `repeats`): what a trial costs without the search, on this machine now."""
    import statistics

    from workbench.sim.batch import run_batch
    from workbench.sim.registry import ControllerSpec, make_controller
    from workbench.sim.scenario import builtin_scenario
    from workbench.study.experiments import shortened

    sc = builtin_scenario("paper-case1")
    sc = shortened(sc) if quick else sc
    spec = ControllerSpec("tdc", {"estimator": "raw"})
    run_batch([sc] * 20, lambda: make_controller(spec), range(20))  # compiled, warm
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        run_batch([sc] * 20, lambda: make_controller(spec), range(20))
        times.append(time.perf_counter() - start)
    return statistics.median(times)


def bench_search(quick: bool) -> dict[str, Any]:
    """The two tunes of the targets (quick: a few short trials, a smoke test), and one bare
    TDC trial beside them (the wall time a busy machine gives a trial)."""
    tdc = tune_dict("TDC", "tdc", {"estimator": "raw"}, 100, 20)
    enkf = tune_dict("EnKF-TDE (N=100)", "enkf_tde",
                     {"estimator_options": {"n_ensemble": 100}}, 50, 10)  # fmt: skip
    bare = bare_trial_s(quick)
    out = {"tdc": _one(tdc, quick), "enkf": _one(enkf, quick), "bare_tdc_trial_s": bare}
    trials = out["tdc"]["trials"]
    # two trials run side by side: a round costs one bare trial on two free cores
    out["tdc"]["wall_over_bare_trials"] = out["tdc"]["wall_s"] / (bare * trials / 2)
    return out


def search_targets(search: dict[str, Any]) -> list[tuple[str, float | None, float]]:
    """(name, measured, limit) of each target; all are at most the limit."""
    tdc, enkf = search["tdc"], search["enkf"]
    return [
        ("tune TDC six gains, 100 trials x 20 seeds (s)", tdc["wall_s"], TARGETS["tdc_tune_s"]),
        (
            "tune EnKF-TDE N=100, 50 trials x 10 seeds (s)",
            enkf["wall_s"],
            TARGETS["enkf_tune_s"],
        ),  # fmt: skip
        (
            "search overhead / TDC trial time (share)",
            tdc["overhead_share"],
            TARGETS["overhead_share"],
        ),  # fmt: skip
    ]


def search_markdown(search: dict[str, Any]) -> list[str]:
    lines = ["", "## Search (tune by search, paper case 1, six gains)", ""]
    lines += ["| tune | trials x seeds | wall s | trials' runs s | sampler + storage s | share |"]
    lines += ["|---|---:|---:|---:|---:|---:|"]
    for key, label in (("tdc", "TDC"), ("enkf", "EnKF-TDE N=100")):
        r = search[key]
        share = "n/a" if r["overhead_share"] is None else f"{100 * r['overhead_share']:.1f} %"
        lines.append(
            f"| {label} | {r['trials']} x {r['seeds']} | {r['wall_s']:.1f} | "
            f"{r['trials_s']:.1f} | {r['search_s']:.2f} | {share} |"
        )
    lines += [
        "",
        f"One TDC trial's runs alone (20 seeds in one batch, this process): "
        f"{search['bare_tdc_trial_s']:.3f} s; the TDC tune took "
        f"{search['tdc']['wall_over_bare_trials']:.2f}x its trials' bare time on two cores.",
    ]
    return lines
