"""stress: one controller fixed, the scenario's fields searched for the point where the
objective (an error, over the seeds: by default the worst seed) is largest, or where it leaves
a bound (`bound`: e.g. the largest error after `steady_start` at most 0.5 m). The worst case
found is re-run on its worst seed with its trace, and written as a scenario file
(`data/worst_case.toml`: the scenario at that point, with that seed) that reproduces it.
"""

from __future__ import annotations

import math
from typing import Any

from workbench.study.results import atomic_write_text
from workbench.study.search.context import SearchContext, TrialRecord
from workbench.study.search.optuna_driver import Ask, Searched, best_trial, history
from workbench.study.search.scenario_toml import scenario_toml
from workbench.study.search.searchfile import SCENARIO_SPACE
from workbench.study.search.space import scenario_data_at

STUDY = "stress"
PHASE_TRIAL = "trial"
PHASE_WORST = "worst"
WORST_FILE = "worst_case.toml"


def searched(ctx: SearchContext) -> list[Searched]:
    spec = ctx.file.search
    space = spec.spaces[SCENARIO_SPACE]
    return [Searched(STUDY, space, "", True, spec.sampler, spec.sampler_seed)]


def evaluator(ctx: SearchContext):
    controller = ctx.file.study.controllers[0]

    def make(ask: Ask) -> TrialRecord:
        labels = {"search": STUDY, "trial": ask.number, "phase": PHASE_TRIAL}
        cell = ctx.cell_at(controller, ask.point, ctx.seeds, whole_scenario=True, labels=labels)
        return TrialRecord(STUDY, ask.number, PHASE_TRIAL, dict(ask.point), cell)

    return ctx.evaluator(make)


def conclude(ctx: SearchContext, studies: list[Searched]) -> dict[str, Any]:
    """Every trial's record (from the stored history), the worst case with its trace on its
    worst seed, and the scenario file that reproduces it."""
    (s,) = studies
    controller = ctx.file.study.controllers[0]
    ctx.records.clear()
    records = []
    for h in history(s):
        if h["state"] != "complete":
            continue
        labels = {"search": STUDY, "trial": h["trial"], "phase": PHASE_TRIAL}
        cell = ctx.cell_at(controller, h["point"], ctx.seeds, whole_scenario=True, labels=labels)
        records.append(TrialRecord(STUDY, h["trial"], PHASE_TRIAL, h["point"], cell))
    ctx.run(records)
    worst = best_trial(history(s), maximize=True)
    bound = ctx.file.search.bound
    out: dict[str, Any] = {
        "use": "stress",
        "controller": controller.label,
        "controller_name": controller.spec.name,
        "controller_options": dict(controller.spec.options),
        "bound": bound,
    }
    if worst is None:
        return {**out, "worst": None, "falsified": None}
    rec = next(r for r in records if r.trial == worst["trial"])
    i = max(range(len(rec.seed_values)), key=lambda j: (rec.seed_values[j], -j))
    seed = rec.cell.seeds[i]
    labels = {"search": STUDY, "trial": worst["trial"], "phase": PHASE_WORST}
    cell = ctx.cell_at(
        controller, worst["point"], (seed,), whole_scenario=True, traced=True, labels=labels
    )
    (again,) = ctx.run([TrialRecord(STUDY, worst["trial"], PHASE_WORST, worst["point"], cell)])
    entry = ctx.file.study.scenarios[0]
    data = scenario_data_at(entry.data, entry.scenario, worst["point"])
    built = cell.scenario  # as run: quick mode and the file's steady_start included
    data = {**data, "duration": built.duration, "steady_start": built.steady_start}
    text = scenario_toml(
        {**data, "name": f"{entry.label} worst case", "seed": seed},
        f"The worst case a stress search of {controller.label!r} found "
        f"(trial {worst['trial']}, seed {seed}).",
    )
    atomic_write_text(ctx.runner.store.data / WORST_FILE, text)
    value = again.seed_values[0]
    return {
        **out,
        "worst": {**again.as_dict(), "trial_value": worst["value"], "seed": seed},
        "worst_value": value,
        "falsified": None if bound is None else bool(math.isfinite(value) and value > bound),
        "status": ctx.runner.rows[again.run_ids[0]].get("status"),
        "scenario_toml": text,
        "scenario_file": f"data/{WORST_FILE}",
    }
