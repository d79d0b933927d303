"""Helpers for a researcher's own test suite: the search as a bounded-error check.

    from workbench.testing import assert_bounded

    def test_my_law_stays_within_half_a_metre():
        assert_bounded(
            "my_law.py:MyLaw",
            {"drag_scale": (0.5, 2.0), "current.x": (0.0, 0.5)},
            bound=0.5,                       # max |error| after steady_start, m
            budget=40, seeds=3,
        )

`assert_bounded` runs a stress search (docs/search.md): the controller fixed, the scenario's
fields searched for the largest error (by default the largest |error| on any axis after
`steady_start`, on the worst seed). If some point leaves the bound the test fails with one
message naming the case: the point, the seed, the value, and the scenario file that
reproduces it. Passing means the search found no such point within its budget, not a proof.
"""

from __future__ import annotations

import tempfile
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from workbench.errors import UserError

__all__ = ["assert_bounded"]


def _space(space: Mapping[str, Any]) -> dict[str, Any]:
    """(low, high) -> a linear range; a dict is a parameter table; a list the choices."""
    out: dict[str, Any] = {}
    for name, value in space.items():
        if isinstance(value, tuple) and len(value) == 2:
            out[name] = {"low": value[0], "high": value[1]}
        else:
            out[name] = value
    return out


def _controller_name(controller: str) -> str:
    file, sep, cls = controller.rpartition(":")
    if sep and file.endswith(".py"):
        return f"{Path(file).resolve()}:{cls}"
    return controller


def assert_bounded(
    controller: str,
    space: Mapping[str, Any],
    bound: float,
    *,
    budget: int = 30,
    seeds: int | Sequence[int] = 2,
    scenario: str | Mapping[str, Any] = "paper-case1",
    options: Mapping[str, Any] | None = None,
    metric: str = "max_err_steady",
    axes: str = "max",
    over_seeds: str = "worst",
    sampler: str = "tpe",
    sampler_seed: int = 0,
    quick: bool = False,
    jobs: int = 1,
    out: str | Path | None = None,
) -> dict[str, Any]:
    """Fail (AssertionError naming the case) if a stress search of `controller` over the
    scenario fields in `space` finds the objective above `bound`; else return the worst case.

    `controller`: a registry name or `path/to/file.py:Class`, with `options`. `scenario`: a
    built-in name, a scenario file (.toml), or a table `{"base": "paper-case1", ...fields}`.
    `space`: field -> (low, high), a parameter table ({"low", "high", "log"}) or a list of
    choices; vector components as `current.x`. `out` keeps the search's report directory."""
    if isinstance(scenario, str):
        name = str(Path(scenario).resolve()) if scenario.endswith(".toml") else scenario
        entry: dict[str, Any] = {"label": "case", "name": name}
    else:
        entry = {"label": "case", **dict(scenario)}
    seed_value: Any = list(seeds) if not isinstance(seeds, int) else seeds
    study = {
        "title": f"assert_bounded {controller}",
        "seeds": seed_value,
        "scenario": [entry],
        "controller": [
            {
                "label": "controller",
                "name": _controller_name(controller),
                "options": dict(options or {}),
            }  # fmt: skip
        ],
        "search": {
            "use": "stress",
            "trials": budget,
            "sampler": sampler,
            "sampler_seed": sampler_seed,
            "bound": bound,
            "objective": {"metric": metric, "axes": axes, "over_seeds": over_seeds},
            "space": {"scenario": _space(space)},
        },
    }
    from workbench.study.search.api import run_search
    from workbench.study.search.space import describe

    def go(directory: Path) -> dict[str, Any]:
        meta = run_search(study, quick=quick, jobs=jobs, out=directory, force=True).study.meta
        worst = meta.get("worst")
        if worst is None:
            raise UserError(f"assert_bounded({controller!r}): no trial finished")
        if meta["falsified"]:
            where = "" if out is None else f" ({Path(directory) / meta['scenario_file']})"
            raise AssertionError(
                f"{controller}: {metric} = {meta['worst_value']:.4g} > bound {bound:g} at "
                f"{describe(worst['point'])}, seed {worst['seed']} (trial {worst['trial']} of "
                f"{budget}); the scenario file that reproduces it{where}:\n"
                f"{meta['scenario_toml']}"
            )
        return {**worst, "value": meta["worst_value"]}

    if out is not None:
        return go(Path(out))
    with tempfile.TemporaryDirectory(prefix="assert-bounded-") as tmp:
        return go(Path(tmp) / "search")
