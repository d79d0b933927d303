"""auv-workbench: reproduce and extend Liu & Li (2021), AUV position control under noise.

The Python API (see docs/python-api.md). Names are resolved on first use, so `import workbench`
stays light (no pandas, matplotlib or solvers until a function needs them):

    load_scenario(name_or_path, **overrides) -> Scenario
    make_controller(name_or_path, **options) -> a controller instance
    run(scenario, controller, seed=...) -> Trace, with .metrics(), .to_dataframe()
    plot_trace(trace, path=None) -> the figure `python -m workbench plot` draws
    run_seeds(scenario, controller, seeds=range(20), jobs=1) -> pandas.DataFrame
    run_study(path_or_dict, *, seeds=None, quick=False, jobs=1, out=None) -> pandas.DataFrame
    load_results(out_dir) -> pandas.DataFrame (the runs of a compare or study output directory)
    metric(unit=..., lower_is_better=...) -> a decorator declaring a study metric (docs/studies.md)

The gymnasium environment is imported by name (it needs the optional extra `[gym]`):
`import workbench.gym` -> `AUVEnv`, `PolicyController`. Plug-in controllers import from
`controllers.api`. Everything else is internal and may change.
"""

from __future__ import annotations

import importlib
from typing import Any

__all__ = [
    "Scenario",
    "Trace",
    "load_results",
    "load_scenario",
    "make_controller",
    "metric",
    "plot_trace",
    "run",
    "run_seeds",
    "run_study",
]

# public name -> module that defines it
_WHERE = {
    "load_scenario": "workbench.api",
    "make_controller": "workbench.api",
    "run": "workbench.api",
    "run_seeds": "workbench.api",
    "plot_trace": "workbench.api",
    "run_study": "workbench.study.api",
    "load_results": "workbench.study.store.frames",
    "metric": "workbench.study.metric_registry",
    "Scenario": "workbench.sim.scenario",
    "Trace": "workbench.sim.trace",
}


def __getattr__(name: str) -> Any:
    module = _WHERE.get(name)
    if module is None:
        raise AttributeError(f"module 'workbench' has no attribute {name!r}")
    value = getattr(importlib.import_module(module), name)
    globals()[name] = value  # resolved once
    return value


def __dir__() -> list[str]:
    return sorted([*globals(), *__all__])
