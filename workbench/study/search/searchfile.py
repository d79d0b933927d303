"""The `[search]` table of a study file: ask a question by search instead of a grid.

    [search]
    use = "tune"                  # tune: each controller's options; stress: the scenario's fields
    trials = 40                   # per controller (tune) or in all (stress)
    sampler = "tpe"               # tpe (default), cmaes, random, grid
    sampler_seed = 0              # same seed, same trials
    seeds = 10                    # the seeds each trial runs on (default: the file's seeds)
    heldout_seeds = 10            # tune: a count (the seeds after the largest training seed)
                                  # or a list; never one of the training seeds
    per_round = 2                 # trials asked together per controller (run side by side)
    objective = { metric = "rms_steady", axes = "norm", over_seeds = "mean" }
    bound = 0.5                   # stress: the bound the objective must stay within
    [search.space.TDC]            # tune: a controller label and its options' ranges
    lam = { low = 0.1, high = 2.0, log = true }
    [search.space.scenario]       # stress: scenario fields
    drag_scale = { low = 0.5, high = 2.0 }
    "current.x" = { low = 0.0, high = 0.5 }

The rest of the file is a study file (docs/studies.md) with one scenario and no sweeps; a
stress names one controller. Every error is one line naming the key, the value and what is
allowed; every end of every range is built and validated before a run.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

from workbench.sim.registry import ControllerSpec
from workbench.study.search.objective import Objective, parse_objective
from workbench.study.search.optuna_driver import SAMPLERS, grid_size
from workbench.study.search.space import (
    VECTOR_AXES,
    Space,
    corners,
    describe,
    options_at,
    parse_space,
    scenario_data_at,
    split_point,
)
from workbench.study.studyfile import (
    MAX_SEEDS,
    StudyError,
    StudyFile,
    parse_seeds,
    parse_study,
    read_study_toml,
)
from workbench.study.studyfile_controllers import check_controller
from workbench.study.studyfile_scenarios import build_scenario
from workbench.study.sweeps import check_scenario_field

USES = ("tune", "stress")
SEARCH_KEYS = {
    "use": f"what the search asks: {', '.join(USES)}",
    "trials": "trials per controller (tune) or in all (stress), 1..100000",
    "sampler": f"the optuna sampler: {', '.join(SAMPLERS)} (default tpe)",
    "sampler_seed": "the sampler's seed, an integer >= 0 (default 0): same seed, same trials",
    "seeds": "the seeds every trial runs on: a count or a list (default: the file's seeds)",
    "heldout_seeds": "tune: the confirmation seeds, a count or a list disjoint from seeds",
    "per_round": "trials asked together per searched controller, 1..64 (default 2)",
    "objective": "{ metric, axes, over_seeds, quantile }",
    "bound": "stress: the objective's bound (a number); a point beyond it falsifies it",
    "space": "[search.space.<controller label>] (tune) or [search.space.scenario] (stress)",
}
MAX_TRIALS = 100_000
MAX_PER_ROUND = 64
SCENARIO_SPACE = "scenario"


@dataclass(frozen=True)
class SearchSpec:
    """A validated `[search]` table (the study file's scenario and controllers beside it)."""

    use: str
    trials: int
    sampler: str
    sampler_seed: int
    seeds: tuple[int, ...]
    heldout_seeds: tuple[int, ...]
    per_round: int
    objective: Objective
    bound: float | None
    spaces: dict[str, Space]  # controller label (tune) or "scenario" (stress) -> its space

    def as_dict(self) -> dict[str, Any]:
        return {
            "use": self.use,
            "trials": self.trials,
            "sampler": self.sampler,
            "sampler_seed": self.sampler_seed,
            "seeds": list(self.seeds),
            "heldout_seeds": list(self.heldout_seeds),
            "per_round": self.per_round,
            "objective": self.objective.as_dict(),
            "bound": self.bound,
            "spaces": {k: [p.as_dict() for p in s.params] for k, s in self.spaces.items()},
        }


@dataclass(frozen=True)
class SearchFile:
    """A study file with a `[search]` table."""

    study: StudyFile
    search: SearchSpec

    @property
    def path(self) -> Path:
        return self.study.path


def has_search(data: dict[str, Any]) -> bool:
    return isinstance(data, dict) and "search" in data


def load_search_file(path: str | Path) -> SearchFile:
    path = Path(path)
    return parse_search(read_study_toml(path), path)


def parse_search(data: dict[str, Any], path: Path) -> SearchFile:
    """The study part (studyfile's parser) and the `[search]` table, both checked."""
    where = path.name

    def fail(text: str) -> StudyError:
        return StudyError(f"{where}: {text}")

    rest = {k: v for k, v in data.items() if k != "search"}
    study = parse_study(rest, path)
    table = data.get("search")
    if not isinstance(table, dict):
        raise fail(f"search = {table!r}: expected a [search] table")
    if study.sweeps:
        raise fail("[[sweep]]: not allowed with [search] (the search chooses the points)")
    if len(study.scenarios) != 1:
        raise fail(f"[[scenario]]: a search needs exactly one scenario, not {len(study.scenarios)}")
    unknown = sorted(set(table) - set(SEARCH_KEYS))
    if unknown:
        raise fail(f"[search] {unknown[0]}: unknown key; allowed: {', '.join(SEARCH_KEYS)}")
    use = table.get("use")
    if use not in USES:
        raise fail(f"[search] use = {use!r}: allowed {', '.join(USES)}, fit")
    trials = _int(table.get("trials", 40), "[search] trials", 1, MAX_TRIALS, fail)
    sampler = table.get("sampler", "tpe")
    if sampler not in SAMPLERS:
        raise fail(f"[search] sampler = {sampler!r}: allowed {', '.join(SAMPLERS)}")
    seed = _int(table.get("sampler_seed", 0), "[search] sampler_seed", 0, 2**32 - 1, fail)
    per_round = _int(table.get("per_round", 2), "[search] per_round", 1, MAX_PER_ROUND, fail)
    seeds = study.seeds
    if "seeds" in table:
        seeds = parse_seeds(table["seeds"], "[search] seeds", fail)
    heldout: tuple[int, ...] = ()
    if use == "tune":
        heldout = _heldout(table.get("heldout_seeds", len(seeds)), seeds, fail)
    elif "heldout_seeds" in table:
        raise fail('[search] heldout_seeds: only with use = "tune"')
    objective = parse_objective(
        table.get("objective"), "[search] objective", fail, maximize=use == "stress"
    )
    bound = table.get("bound")
    if use == "tune" and bound is not None:
        raise fail('[search] bound: only with use = "stress"')
    if bound is not None and (isinstance(bound, bool) or not isinstance(bound, int | float)):
        raise fail(f"[search] bound = {bound!r}: expected a number")
    spaces = _spaces(table.get("space"), use, study, fail)
    if sampler == "grid":
        for label, space in spaces.items():
            keyed = [(p.name, p) for p in space.params]
            if grid_size(keyed) > MAX_TRIALS:
                raise fail(f"[search.space.{label}]: a grid of more than {MAX_TRIALS} points")
    spec = SearchSpec(
        use, trials, str(sampler), seed, seeds, heldout, per_round, objective,
        None if bound is None else float(bound), spaces,
    )  # fmt: skip
    return SearchFile(study, spec)


def _int(value: Any, key: str, lo: int, hi: int, fail: Any) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or not lo <= value <= hi:
        raise fail(f"{key} = {value!r}: allowed integers {lo}..{hi}")
    return value


def _heldout(value: Any, seeds: tuple[int, ...], fail: Any) -> tuple[int, ...]:
    """A count n: the n seeds after the largest training seed; or a list disjoint from them."""
    key = "[search] heldout_seeds"
    if isinstance(value, int) and not isinstance(value, bool):
        if not 1 <= value <= MAX_SEEDS:
            raise fail(f"{key} = {value!r}: allowed a count 1..{MAX_SEEDS} or a list of seeds")
        start = max(seeds) + 1
        return tuple(range(start, start + value))
    out = parse_seeds(value, key, fail)
    shared = sorted(set(out) & set(seeds))
    if shared:
        raise fail(
            f"{key}: seed {shared[0]} is also a training seed; held-out seeds must be disjoint "
            "from [search] seeds"
        )
    return out


def _spaces(value: Any, use: str, study: StudyFile, fail: Any) -> dict[str, Space]:
    labels = [c.label for c in study.controllers]
    if not isinstance(value, dict) or not value:
        wanted = "<controller label>" if use == "tune" else SCENARIO_SPACE
        raise fail(f"[search.space.{wanted}]: a search needs a space")
    if use == "stress":
        extra = sorted(set(value) - {SCENARIO_SPACE})
        if extra:
            raise fail(
                f"[search.space.{extra[0]}]: a stress searches the scenario's fields only "
                f"([search.space.{SCENARIO_SPACE}]); its controller stays fixed"
            )
        if len(labels) != 1:
            raise fail(f"[[controller]]: a stress tests one controller, not {len(labels)}")
    else:
        for key in value:
            if key not in labels:
                raise fail(
                    f"[search.space.{key}]: not a controller label; labels: {', '.join(labels)}"
                )
        missing = [label for label in labels if label not in value]
        if missing:
            raise fail(
                f"[search.space.{missing[0]}]: missing; a tune searches every controller "
                "with the same budget"
            )
    spaces = {k: parse_space(v, f"[search.space.{k}]", fail) for k, v in value.items()}
    _check_ends(spaces, study, fail)
    return spaces


def _check_ends(spaces: dict[str, Space], study: StudyFile, fail: Any) -> None:
    """Build the scenario or controller at every end of every range (and every choice)."""
    from workbench.sim.registry import controller_entries

    entry = study.scenarios[0]
    by_label = {c.label: c for c in study.controllers}
    entries = controller_entries(list(study.sources))
    for label, space in spaces.items():
        whole = label == SCENARIO_SPACE
        _, fields = split_point({n: None for n in space.names}, whole)
        for name in fields:
            field, dot, axis = name.partition(".")
            built = getattr(entry.scenario, field, 0)
            vector = dot and axis in VECTOR_AXES and isinstance(built, tuple)
            check_scenario_field(field if vector else name, f"[search.space.{label}] {name}", fail)
        for point in corners(space):
            options, fields = split_point(point, whole)
            where = f"[search.space.{label}] at {describe(point)}:"
            if fields:
                data = scenario_data_at(entry.data, entry.scenario, fields)
                build_scenario(
                    data, entry.default_name, study.steady_start, f"{study.path.name}: {where}"
                )
            if not whole:
                c = by_label[label]
                spec = ControllerSpec(c.spec.name, options_at(c.spec.options, options), label)
                check_controller(spec, entries, where.rstrip(":"), fail)
