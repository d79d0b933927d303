"""The public MPC toolkit: the parts the built-in MPC is made of, for a researcher's own MPC.

Its names are part of the public plug-in API: a plug-in imports them from `controllers.api`,
which re-exports this module's `__all__` (they stay importable from here too; the modules behind
them are internal and may move). The formulation, the input vector and a worked example:
docs/mpc.md and examples/terminal_cost_mpc.py.

  model        AxisModel (per-axis M v_dot = tau - K v - g), zoh_integrals, discretise (exact
               zero-order hold over Ts), input_unit (the force one unit of input move stands for),
               dare_terminal_weight (a terminal weight from the discrete Riccati equation)
  condensing   condense (per-axis weights, a blocking matrix, a terminal weight, extra affine
               inputs), hold_blocking, CondensedMPC (P, A, G: [q; l; u] = G @ z), InputLayout and
               BASE_INPUTS (the named slices of z), build_condensed (the built-in's options)
  solving      QPBackend (the interface), make_backend, resolve_solver, backend_names,
               all_backend_pairs, EXACT (the active-set pairs), QPError
  controller   PredictiveController (decision/hold bookkeeping, the solve, warm start, the
               fallback to the previous plan, QP hooks), QPRecord, QPHook
"""

from __future__ import annotations

from controllers.mpc_base import PredictiveController, QPHook, QPRecord
from controllers.mpc_condense import (
    BASE_INPUTS,
    CondensedMPC,
    InputLayout,
    build_condensed,
    condense,
    hold_blocking,
)
from controllers.mpc_model import (
    AxisModel,
    dare_terminal_weight,
    discretise,
    input_unit,
    zoh_integrals,
)
from controllers.qp_backends import (
    EXACT,
    all_backend_pairs,
    backend_names,
    make_backend,
    resolve_solver,
)
from controllers.qp_base import QPBackend, QPError

__all__ = [
    "BASE_INPUTS",
    "EXACT",
    "AxisModel",
    "CondensedMPC",
    "InputLayout",
    "PredictiveController",
    "QPBackend",
    "QPError",
    "QPHook",
    "QPRecord",
    "all_backend_pairs",
    "backend_names",
    "build_condensed",
    "condense",
    "dare_terminal_weight",
    "discretise",
    "hold_blocking",
    "input_unit",
    "make_backend",
    "resolve_solver",
    "zoh_integrals",
]
