"""The public plug-in API: everything a controller or estimator plug-in may import.

A plug-in imports only from this module (and numpy, and its own solver):

    from controllers.api import ControlContext, DeadReckoning, Observation, require

Every other module of `controllers` and `workbench` is internal and may change without notice.
The names in `__all__` are a promise: `API_VERSION` follows semantic versioning (a name
removed or changed incompatibly is a major version; a name added is a minor version), every
change is an entry in CHANGELOG.md, and a name that moves keeps working from its old place
with a DeprecationWarning naming the new one for at least one minor release.

What is here, and why a plug-in needs it:
  - the interface: `Controller`, `ControlContext`, `Observation`, `NominalModel`, `AXES`;
  - the optional batch protocol (many seeds at once): `BatchController`, `ObservationBatch`,
    `batch_version` (the batch version of an estimator, or None);
  - options: `make_options` (a frozen options dataclass from user values, unknown keys and bad
    types refused), `require` (a range check whose error names option, value and range);
  - estimators: the `Estimator` protocol, `make_estimator(name, **options)`, and for a law
    that carries one `with_estimator`, `check_estimator`, `estimator_names`;
  - `DeadReckoning` (the position a law believes: integrated from v_hat, or from the
    observation's position fix when the scenario gives one, `DeadReckoning.correct`), the same
    on plain floats `position_from_fix`, and `ControllerError` (a user error, shown in one line
    without a traceback).
"""

from __future__ import annotations

from controllers import mpc_toolkit
from controllers.base import (
    AXES,
    BatchController,
    ControlContext,
    Controller,
    ControllerError,
    DeadReckoning,
    Estimator,
    NominalModel,
    Observation,
    ObservationBatch,
    make_options,
    position_from_fix,
    require,
)
from controllers.estimator_registry import (
    batch_version,
    check_estimator,
    estimator_names,
    make_estimator,
    with_estimator,
)
from controllers.mpc_toolkit import *  # noqa: F403 - the MPC toolkit (docs/mpc.md): its __all__

API_VERSION = "1.1.0"  # semantic version of this module's promise (CHANGELOG.md)


__all__ = [
    "API_VERSION",
    "AXES",
    "BatchController",
    "ControlContext",
    "Controller",
    "ControllerError",
    "DeadReckoning",
    "Estimator",
    "NominalModel",
    "Observation",
    "ObservationBatch",
    "batch_version",
    "check_estimator",
    "estimator_names",
    "make_estimator",
    "make_options",
    "position_from_fix",
    "require",
    "with_estimator",
]
__all__ += mpc_toolkit.__all__  # the MPC toolkit's names, from its own list
__all__.sort()  # one sorted list, as `dir` shows it
