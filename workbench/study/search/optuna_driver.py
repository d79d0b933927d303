"""Optuna as the search engine: samplers, in-memory optuna studies kept on disk by the trial
store (`data/search.sqlite` inside the output directory, workbench.study.search.trial_store),
and the ask/tell loop.

Same sampler seed, same trials: before each trial the sampler is built again with a seed
derived from (sampler seed, trial number), so trial n depends only on the seed and the trials
before it, never on how many processes asked before or whether the search was restarted.
Trials are asked in rounds (`per_round` per study, every study of a tune in lockstep) and a
round's cells run together (both cores, or several trials in one batch); the rounds are the
same with or without a restart: a trial of a round sees the trials of the earlier rounds only
(TPE without its constant liar). A round's asks are stored together before its runs start, so
a search killed mid-round leaves that whole round RUNNING with its points; `--resume` rebuilds
each study from its finished trials, asks that round again with the same points, runs it (its
finished runs come from the results database) and goes on: a resumed search has the same
trials and best point as one that ran through.
"""

from __future__ import annotations

import logging
import time
import warnings
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from workbench.errors import UserError
from workbench.study.search.space import Param, Space
from workbench.study.search.trial_store import TrialStore, finished, frozen

SAMPLERS = ("tpe", "cmaes", "random", "grid")
GRID_POINTS = 5  # values per range parameter on the grid sampler's grid (without a `step`)


def quiet_optuna() -> Any:
    """optuna, with its log lines and experimental-feature warnings silenced."""
    import optuna

    optuna.logging.set_verbosity(logging.WARNING)
    optuna.logging.disable_default_handler()
    warnings.filterwarnings("ignore", category=optuna.exceptions.ExperimentalWarning)
    return optuna


def trial_seed(seed: int, number: int) -> int:
    """The sampler seed of trial `number`: a function of the search's seed and the number."""
    return int(np.random.SeedSequence([seed, number]).generate_state(1)[0])


def grid_of(params: Sequence[tuple[str, Param]]) -> dict[str, list[Any]]:
    return {key: p.grid(GRID_POINTS) for key, p in params}


def grid_size(params: Sequence[tuple[str, Param]]) -> int:
    n = 1
    for values in grid_of(params).values():
        n *= len(values)
    return n


def make_sampler(name: str, seed: int, params: Sequence[tuple[str, Param]]) -> Any:
    """A fresh sampler of the kind `name` seeded with `seed` (params: key -> Param, for the
    grid)."""
    optuna = quiet_optuna()
    if name == "tpe":  # no constant liar: a round's trials see exactly the earlier rounds
        return optuna.samplers.TPESampler(seed=seed, constant_liar=False)
    if name == "cmaes":
        return optuna.samplers.CmaEsSampler(seed=seed, warn_independent_sampling=False)
    if name == "random":
        return optuna.samplers.RandomSampler(seed=seed)
    if name == "grid":
        return optuna.samplers.GridSampler(grid_of(params), seed=seed)
    raise UserError(f"sampler = {name!r}: allowed {', '.join(SAMPLERS)}")


@dataclass
class Searched:
    """One optuna study of a search: its name, direction, parameter keys and sampler."""

    name: str
    space: Space
    prefix: str
    maximize: bool
    sampler: str
    seed: int
    study: Any = None  # the in-memory optuna study
    stale: list[dict[str, Any]] = field(default_factory=list)  # a killed round's stored rows

    @property
    def keyed(self) -> list[tuple[str, Param]]:
        return [(self.prefix + p.name, p) for p in self.space.params]

    def point_of(self, params: dict[str, Any]) -> dict[str, Any] | None:
        """The point of stored trial params (None if a parameter is missing)."""
        out = {}
        for key, p in self.keyed:
            if key not in params:
                return None
            out[p.name] = params[key]
        return out


def open_studies(out: Path, searched: Sequence[Searched], *, resume: bool) -> TrialStore:
    """Each study as an in-memory optuna study, afresh or (resume) rebuilt from the search's
    trial store in `out` (data/search.sqlite): its finished trials added in order; a round
    left RUNNING is asked again by `run_rounds`."""
    optuna = quiet_optuna()
    store = TrialStore(out)
    for s in searched:
        direction = "maximize" if s.maximize else "minimize"
        info = store.study(s.name) if resume else None
        if info is not None and info["direction"] != direction:
            raise UserError(
                f"--resume: the stored search {s.name!r} was a {info['direction']} search; run "
                "without --resume to start it again"
            )
        if info is None:
            store.reset(s.name, direction, s.sampler, s.seed)
        s.study = optuna.create_study(
            direction=direction, sampler=make_sampler(s.sampler, s.seed, s.keyed)
        )
        rows = store.trials(s.name)
        done = finished(rows)
        if [r["number"] for r in done] != list(range(len(done))):
            raise UserError(
                f"--resume: the stored search {s.name!r} has gaps in its trials; run without "
                "--resume to start it again"
            )
        for row in done:
            s.study.add_trial(frozen(row))
        s.stale = [r for r in rows if r["state"] == "RUNNING"]
    return store


@dataclass(frozen=True)
class Ask:
    """A trial to evaluate: which study, its number, its point."""

    searched: Searched
    number: int
    point: dict[str, Any]


Evaluate = Callable[[list[Ask]], list[float]]


def run_rounds(
    searched: Sequence[Searched],
    store: TrialStore,
    trials: int,
    per_round: int,
    evaluate: Evaluate,
    on_round: Callable[[int], None] | None = None,
) -> float:
    """Ask, evaluate and tell until each study holds `trials` finished trials, one round at a
    time: the round's asks stored (RUNNING), its cells run, its results stored. A round a
    killed search left RUNNING is run first, with its stored points. Returns the seconds
    spent in the sampler and the trial store (the search's own overhead)."""
    quiet_optuna()
    start = time.perf_counter()
    spent = 0.0
    stale = [a for s in searched for a in _ask_again(s)]
    while True:
        asks: list[Ask] = stale
        if not asks:
            for s in searched:
                for _ in range(min(per_round, trials - _finished(s))):
                    asks.append(_ask(s))
            if asks:
                store.put((a.searched.name, _frozen(a)) for a in asks)
        stale = []
        if not asks:
            return spent + (time.perf_counter() - start)
        spent += time.perf_counter() - start
        values = evaluate(asks)
        start = time.perf_counter()
        _tell(asks, values)
        store.put((a.searched.name, _frozen(a)) for a in asks)
        if on_round is not None:
            on_round(len(asks))


def _ask_again(s: Searched) -> list[Ask]:
    """The stored RUNNING round of a killed search, asked again with its points, numbers and
    the sampler's attributes as they were."""
    out = []
    for row in s.stale:
        number = len(s.study.get_trials(deepcopy=False))
        if row["number"] != number:
            raise UserError(
                f"--resume: the stored search {s.name!r} has trial {row['number']} running "
                f"after {number} trials; run without --resume to start it again"
            )
        s.study.enqueue_trial(row["params"])
        trial = s.study.ask()
        for key, value in row["system_attrs"].items():
            if key != "fixed_params":
                s.study._storage.set_trial_system_attr(trial._trial_id, key, value)
        point = s.space.suggest(trial, s.prefix)
        out.append(Ask(s, trial.number, point))
    s.stale = []
    return out


def _frozen(ask: Ask) -> Any:
    return ask.searched.study._storage.get_trial(
        ask.searched.study._storage.get_trial_id_from_study_id_trial_number(
            ask.searched.study._study_id, ask.number
        )
    )


def _finished(s: Searched) -> int:
    optuna = quiet_optuna()
    state = optuna.trial.TrialState
    return len(s.study.get_trials(deepcopy=False, states=(state.COMPLETE, state.FAIL)))


def _ask(s: Searched) -> Ask:
    number = len(s.study.get_trials(deepcopy=False))
    s.study.sampler = make_sampler(s.sampler, trial_seed(s.seed, number), s.keyed)
    trial = s.study.ask()
    return Ask(s, trial.number, s.space.suggest(trial, s.prefix))


def _tell(asks: Sequence[Ask], values: Sequence[float]) -> None:
    optuna = quiet_optuna()
    for ask, value in zip(asks, values, strict=True):
        if value != value:  # NaN: no seed gave a value
            ask.searched.study.tell(ask.number, state=optuna.trial.TrialState.FAIL)
        else:
            ask.searched.study.tell(ask.number, float(value))


def history(s: Searched) -> list[dict[str, Any]]:
    """Every trial of a study: number, point, value (None if failed), best so far."""
    out: list[dict[str, Any]] = []
    best: float | None = None
    for t in s.study.get_trials(deepcopy=False):
        value = t.value if t.state.name == "COMPLETE" else None
        if value is not None:
            better = best is None or (value > best if s.maximize else value < best)
            best = value if better else best
        out.append(
            {
                "trial": t.number,
                "state": t.state.name.lower(),
                "point": s.point_of(t.params) or {},
                "value": value,
                "best_so_far": best,
            }
        )
    return out


def best_trial(rows: Sequence[dict[str, Any]], maximize: bool) -> dict[str, Any] | None:
    """The best finished trial of a history (the first one on ties)."""
    done = [r for r in rows if r["value"] is not None]
    if not done:
        return None
    key = (
        (lambda r: (-r["value"], r["trial"])) if maximize else (lambda r: (r["value"], r["trial"]))
    )
    return min(done, key=key)
