"""tune: each controller of the file searched over its own options (and, named
`scenario.<field>`, the scenario fields it takes as gains, e.g. TDC's `kp` and `kd`) with the
same trial budget on the training seeds; then its best point and its default run again on the
held-out seeds (disjoint from the training seeds, checked), where the report compares them
(paired, per seed) and compares the tuned controllers with each other.
"""

from __future__ import annotations

from typing import Any

from workbench.study.search.context import SearchContext, TrialRecord
from workbench.study.search.optuna_driver import Ask, Searched, best_trial, history

PHASE_TRAIN = "train"
PHASE_DEFAULT_TRAIN = "default-train"
PHASE_TUNED = "heldout-tuned"
PHASE_DEFAULT = "heldout-default"


def study_name(label: str) -> str:
    return f"tune:{label}"


def searched(ctx: SearchContext) -> list[Searched]:
    spec = ctx.file.search
    return [
        Searched(
            study_name(c.label), spec.spaces[c.label], "", False, spec.sampler, spec.sampler_seed
        )  # fmt: skip
        for c in ctx.file.study.controllers
    ]


def _controller(ctx: SearchContext, name: str) -> Any:
    return next(c for c in ctx.file.study.controllers if study_name(c.label) == name)


def evaluator(ctx: SearchContext):
    def make(ask: Ask) -> TrialRecord:
        c = _controller(ctx, ask.searched.name)
        cell = ctx.cell_at(
            c,
            ask.point,
            ctx.seeds,
            labels={"search": ask.searched.name, "trial": ask.number, "phase": PHASE_TRAIN},
        )
        return TrialRecord(ask.searched.name, ask.number, PHASE_TRAIN, dict(ask.point), cell)

    return ctx.evaluator(make)


def conclude(ctx: SearchContext, studies: list[Searched]) -> dict[str, Any]:
    """Every trial's record (rebuilt from the stored history: a resumed search did not run the
    earlier trials in this process; their runs come from the results database), then the
    default on the training seeds and the best point and the default on the held-out seeds."""
    ctx.records.clear()
    records: list[TrialRecord] = []
    controllers = []
    for s in studies:
        c = _controller(ctx, s.name)
        for h in history(s):
            if h["state"] != "complete":
                continue
            cell = ctx.cell_at(
                c,
                h["point"],
                ctx.seeds,
                labels={"search": s.name, "trial": h["trial"], "phase": PHASE_TRAIN},
            )
            records.append(TrialRecord(s.name, h["trial"], PHASE_TRAIN, h["point"], cell))
    ctx.run(records)
    confirm: list[TrialRecord] = []
    for s in studies:
        c = _controller(ctx, s.name)
        best = best_trial(history(s), maximize=False)
        entry: dict[str, Any] = {"search": s.name, "controller": c.label, "best": best}
        default = ctx.cell_at(
            c, {}, ctx.seeds, labels={"search": s.name, "phase": PHASE_DEFAULT_TRAIN}
        )
        confirm.append(TrialRecord(s.name, None, PHASE_DEFAULT_TRAIN, {}, default))
        if best is not None:
            labels = {"search": s.name, "trial": best["trial"], "phase": PHASE_TUNED}
            tuned = ctx.cell_at(c, best["point"], ctx.heldout, traced=True, labels=labels)
            confirm.append(TrialRecord(s.name, best["trial"], PHASE_TUNED, best["point"], tuned))
        held = ctx.cell_at(
            c, {}, ctx.heldout, traced=True, labels={"search": s.name, "phase": PHASE_DEFAULT}
        )
        confirm.append(TrialRecord(s.name, None, PHASE_DEFAULT, {}, held))
        controllers.append(entry)
    ctx.run(confirm)
    for entry in controllers:
        for rec in confirm:
            if rec.search == entry["search"]:
                entry[rec.phase] = rec.as_dict()
    return {"use": "tune", "controllers": controllers}
