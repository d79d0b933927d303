"""Optuna as the search engine: samplers, the study stored in SQLite inside the output
directory (`data/search.sqlite`, beside the results database), and the ask/tell loop.

Same sampler seed, same trials: before each trial the sampler is built again with a seed
derived from (sampler seed, trial number), so trial n depends only on the seed and the trials
before it, never on how many processes asked before or whether the search was restarted.
Trials are asked in rounds (`per_round` per study, every study of a tune in lockstep) and a
round's cells run together (both cores, or several trials in one batch); the rounds are the
same with or without a restart. A search killed mid-round leaves that round's trials RUNNING
in the storage with their points; `--resume` runs those points again (their finished runs
come from the results database) before asking new trials, so a resumed search has the same
trials and best point as one that ran through.
"""

from __future__ import annotations

import logging
import warnings
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from workbench.errors import UserError
from workbench.study.search.space import Param, Space

SAMPLERS = ("tpe", "cmaes", "random", "grid")
STORAGE_FILE = "search.sqlite"
GRID_POINTS = 5  # values per range parameter on the grid sampler's grid (without a `step`)


def quiet_optuna() -> Any:
    """optuna, with its log lines and experimental-feature warnings silenced."""
    import optuna

    optuna.logging.set_verbosity(logging.WARNING)
    optuna.logging.disable_default_handler()
    warnings.filterwarnings("ignore", category=optuna.exceptions.ExperimentalWarning)
    return optuna


def storage_path(out: Path) -> Path:
    return Path(out) / "data" / STORAGE_FILE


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
    if name == "tpe":
        return optuna.samplers.TPESampler(seed=seed)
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
    study: Any = None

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


def open_studies(out: Path, searched: Sequence[Searched], *, resume: bool) -> None:
    """Open (resume) or create afresh each study in `data/search.sqlite` of `out`."""
    optuna = quiet_optuna()
    path = storage_path(out)
    path.parent.mkdir(parents=True, exist_ok=True)
    storage = optuna.storages.RDBStorage(
        f"sqlite:///{path}", engine_kwargs={"connect_args": {"timeout": 60}}
    )
    names = {s.study_name for s in optuna.study.get_all_study_summaries(storage)}
    for s in searched:
        if s.name in names and not resume:
            optuna.delete_study(study_name=s.name, storage=storage)
        s.study = optuna.create_study(
            study_name=s.name,
            storage=storage,
            direction="maximize" if s.maximize else "minimize",
            sampler=make_sampler(s.sampler, s.seed, s.keyed),
            load_if_exists=True,
        )
        wanted = "MAXIMIZE" if s.maximize else "MINIMIZE"
        if s.study.direction.name != wanted:
            raise UserError(
                f"--resume: the stored search {s.name!r} was a {s.study.direction.name.lower()} "
                "search; run without --resume (or with --force) to start it again"
            )


@dataclass(frozen=True)
class Ask:
    """A trial to evaluate: which study, its number, its point."""

    searched: Searched
    number: int
    point: dict[str, Any]


Evaluate = Callable[[list[Ask]], list[float]]


def run_rounds(
    searched: Sequence[Searched],
    trials: int,
    per_round: int,
    evaluate: Evaluate,
    on_round: Callable[[int], None] | None = None,
) -> None:
    """Ask, evaluate and tell until each study holds `trials` finished trials. Trials left
    RUNNING by a killed search are evaluated first, with their stored points."""
    optuna = quiet_optuna()
    state = optuna.trial.TrialState
    stale: list[Ask] = []
    for s in searched:
        for t in s.study.get_trials(deepcopy=False, states=(state.RUNNING, state.WAITING)):
            point = s.point_of(t.params)
            if point is None:  # killed between asking and its last parameter: no point
                s.study.tell(t.number, state=state.FAIL)
            else:
                stale.append(Ask(s, t.number, point))
    if stale:
        _tell(stale, evaluate(stale))
        if on_round is not None:
            on_round(len(stale))
    while True:
        asks: list[Ask] = []
        for s in searched:
            done = _finished(s)
            for _ in range(min(per_round, trials - done)):
                asks.append(_ask(s))
        if not asks:
            return
        _tell(asks, evaluate(asks))
        if on_round is not None:
            on_round(len(asks))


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
