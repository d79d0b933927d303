"""QP backends behind one small interface, so the MPC can be solved (and cross-checked) by many.

Every backend solves the same dense convex QP

    minimise 0.5 x' P x + q' x   subject to   l <= A x <= u,

with P (n x n, positive definite) and A (m x n) fixed at `setup` and only q, l, u changing.
`setup(P, A, l, u)` builds the solver once; `solve(q, l, u) -> (x, ok, solver_time_ns | None)`.
The vectors live in one contiguous buffer `data` = [q; l; u] (views `q`, `l`, `u`): a caller that
wants no per-call copies writes straight into it and calls `solve()` with no arguments. `x` is a
view into the backend's own output (valid until the next solve): copy what you keep.

Backends (`REGISTRY`: name -> class, each in its own file `controllers/qp_NAME.py`;
`make_backend(name, solver)`):
  - `casadi`  : a `conic` Function built once and evaluated through `Function.buffer()` on bound
                numpy buffers (no per-call conversion). Plugins daqp (default), qpoases, qrqp, osqp.
                With `error_on_fail` set, a failed solve raises, so success costs nothing to
                detect; the solver's own time is read once, cumulatively, from `stats()` (a
                `stats()` call costs about as much as the solve). qrqp and osqp record no
                solver timer there (casadi keeps none for them through `buffer()`), so for
                those two the buffered call itself is timed (the whole conic evaluation, a
                clock read either side). The HiGHS conic plugin is
                refused: on this problem it returned wrong answers labelled optimal.
  - `osqp`    : the osqp API directly: `setup` once, per call only `update(q, l, u)`, warm start,
                eps 1e-6 + polishing: exact when constraints are active, within eps (scaled)
                otherwise.
                Its own time is `info.run_time` (update + solve + polish).
  - `qpsolvers`: `solve_problem` with daqp (default), quadprog, proxqp, piqp, clarabel. It
                converts the problem on every call: the "careless wrapper" baseline.
  - `cvxpy`   : Parameters q, l, u (DPP, compiled once): the readable reference formulation.
                Solvers CLARABEL (default), OSQP, PIQP, DAQP. Not PROXQP: cvxpy passes it only
                eps_abs/eps_rel, and without the duality-gap check it stops short of the
                optimum by more than the backend cross-check allows.
  - `numpy`   : the unconstrained minimiser x = -P^-1 q from a precomputed inverse. It reports
                success only when that x satisfies the constraints, which is exactly when it is
                the constrained optimum too; otherwise it reports failure (a test helper and the
                closed-form check, not a controller backend one would deploy).

All solver output is silenced (qpOASES prints a banner from C when its memory is created, so
setup runs with the process's stdout/stderr file descriptors pointed at /dev/null).
"""

from __future__ import annotations

from controllers.qp_base import QPBackend, QPError
from controllers.qp_casadi import CasadiBackend
from controllers.qp_cvxpy import CvxpyBackend
from controllers.qp_numpy import NumpyBackend
from controllers.qp_osqp import OSQPBackend
from controllers.qp_qpsolvers import QpsolversBackend

# --- the registry: adding a backend = one file with its class + its import and one entry here ---

REGISTRY: dict[str, type[QPBackend]] = {
    cls.backend: cls
    for cls in (CasadiBackend, OSQPBackend, QpsolversBackend, CvxpyBackend, NumpyBackend)
}
# derived view, for callers that want plain data
EXACT = {(name, s) for name, cls in REGISTRY.items() for s in cls.exact_solvers}


def backend_names(for_control: bool = False) -> tuple[str, ...]:
    """Registered backends; with `for_control`, only those an MPC should run (not `numpy`)."""
    return tuple(n for n, cls in REGISTRY.items() if cls.for_control or not for_control)


def _backend_class(backend: str) -> type[QPBackend]:
    cls = REGISTRY.get(backend)
    if cls is None:
        raise QPError(f"backend={backend!r} not allowed; choose one of {', '.join(REGISTRY)}")
    return cls


def resolve_solver(backend: str, solver: str) -> str:
    """Check a (backend, solver) pair; '' means the backend's default. Case-insensitive."""
    cls = _backend_class(backend)
    if not solver:
        return cls.solvers[0]
    match = {s.lower(): s for s in cls.solvers}.get(solver.lower())
    reason = cls.refused.get(solver.lower())
    if reason:
        raise QPError(f"solver={solver!r} refused for backend {backend}: {reason}")
    if match is None:
        raise QPError(
            f"solver={solver!r} not available for backend {backend}: allowed {cls.solvers}"
        )
    return match


def make_backend(backend: str, solver: str = "") -> QPBackend:
    """A backend object (not yet set up) for a checked (backend, solver) pair."""
    solver = resolve_solver(backend, solver)
    return REGISTRY[backend](solver)


def all_backend_pairs(for_control: bool = False) -> list[tuple[str, str]]:
    """Every (backend, solver) pair this module offers, for cross-checks and benchmarks."""
    return [(b, s) for b in backend_names(for_control) for s in REGISTRY[b].solvers]
