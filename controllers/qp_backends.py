"""QP backends behind one small interface, so the MPC can be solved (and cross-checked) by many.

Every backend solves the same dense convex QP

    minimise 0.5 x' P x + q' x   subject to   l <= A x <= u,

with P (n x n, positive definite) and A (m x n) fixed at `setup` and only q, l, u changing.
`setup(P, A, l, u)` builds the solver once; `solve(q, l, u) -> (x, ok, solver_time_ns | None)`.
The vectors live in one contiguous buffer `data` = [q; l; u] (views `q`, `l`, `u`): a caller that
wants no per-call copies writes straight into it and calls `solve()` with no arguments. `x` is a
view into the backend's own output (valid until the next solve): copy what you keep.

Backends (`REGISTRY`: name -> class; `make_backend(name, solver)`):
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

import contextlib
import os
import time
from typing import Any

import numpy as np

from controllers.qp_base import QPBackend, QPError, quiet_fds

# --- casadi -----------------------------------------------------------------------------------

# casadi plugins whose solve time casadi's stats() leaves at zero through Function.buffer()
UNTIMED_CASADI_SOLVERS = frozenset({"qrqp", "osqp"})


class CasadiBackend(QPBackend):
    """casadi `conic` built once, evaluated through `Function.buffer()` on bound numpy arrays."""

    backend = "casadi"
    solvers = ("daqp", "qpoases", "qrqp", "osqp")
    exact_solvers = frozenset({"daqp", "qpoases", "qrqp"})
    refused = {
        "highs": "casadi's HiGHS conic plugin returned wrong answers labelled optimal "
        "on this problem"
    }
    description = "casadi conic through Function.buffer() (default; daqp)"

    def _options(self) -> dict[str, Any]:
        opts: dict[str, Any] = {"error_on_fail": True, "record_time": True, "print_time": False}
        if self.solver == "qpoases":
            opts.update(printLevel="none", sparse=False, error_on_fail=True)
        elif self.solver == "qrqp":
            opts.update(print_iter=False, print_header=False, print_info=False)
        elif self.solver == "osqp":
            opts["osqp"] = {
                "verbose": False,
                "eps_abs": 1e-10,
                "eps_rel": 1e-10,
                "max_iter": 20000,
                "polishing": True,
                "polish_refine_iter": 10,
            }
        return opts

    def _build(self) -> None:
        import casadi as ca

        p_dm = ca.sparsify(ca.DM(self.P))
        a_dm = ca.sparsify(ca.DM(self.A))
        with quiet_fds():
            fn = ca.conic(
                "mpc_qp",
                self.solver,
                {"h": p_dm.sparsity(), "a": a_dm.sparsity()},
                self._options(),
            )
            self._fn = fn
            self._fb, self._eval = fn.buffer()
        n = self.n
        self._inputs = {
            "h": np.array(p_dm.nonzeros(), dtype=float),
            "g": self.q,
            "a": np.array(a_dm.nonzeros(), dtype=float),
            "lba": self.l,
            "uba": self.u,
            "lbx": np.full(n, -np.inf),
            "ubx": np.full(n, np.inf),
            "x0": np.zeros(n),
            "lam_x0": np.zeros(n),
            "lam_a0": np.zeros(self.m),
            "q": np.zeros(0),
            "p": np.zeros(0),
        }
        for i, name in enumerate(fn.name_in()):
            self._fb.set_arg(i, memoryview(self._inputs[name]))
        self._outputs = {name: np.zeros(fn.nnz_out(i)) for i, name in enumerate(fn.name_out())}
        for i, name in enumerate(fn.name_out()):
            self._fb.set_res(i, memoryview(self._outputs[name]))
        self._x = self._outputs["x"]
        self._first = True
        self._noisy = self.solver == "osqp"
        # casadi's stats time daqp and qpoases; qrqp and osqp get a clock around the call
        self._clocked = self.solver in UNTIMED_CASADI_SOLVERS
        if not self._clocked:
            self.solve_buffered = self._solve  # no per-call time to add up: skip the wrapper

    def _solve(self) -> tuple[np.ndarray, bool, int | None]:
        try:
            if self._first or self._noisy:  # banners; OSQP's unconditional polish message
                self._first = False
                with quiet_fds():
                    ns = self._timed_eval()
            else:
                ns = self._timed_eval()
        except RuntimeError:  # error_on_fail: the solver did not report success
            return self._x, False, None
        return self._x, True, ns

    def _timed_eval(self) -> int | None:
        """The buffered call; its wall time (ns) for a solver casadi does not time itself."""
        if not self._clocked:
            self._eval()
            return None
        t0 = time.perf_counter_ns()
        self._eval()
        return time.perf_counter_ns() - t0

    def warm_start(self, x: np.ndarray) -> None:
        """The primal initial guess of the next solve (casadi's x0 buffer)."""
        self._inputs["x0"][:] = x

    def timing(self) -> tuple[int, int]:
        """Cumulative solver wall time from casadi's stats (read once, not per call); for qrqp
        and osqp the clocked calls' total (successful solves)."""
        if self._clocked:
            return super().timing()
        stats = self._fb.stats()
        t = stats.get("t_wall_solver")
        n = stats.get("n_call_solver")
        if not t or not n:
            return 0, 0
        return int(round(float(t) * 1e9)), int(n)

    def stats(self) -> dict[str, Any]:
        """casadi's statistics of the last solve (return status, iterations)."""
        return dict(self._fb.stats())


# --- OSQP directly ----------------------------------------------------------------------------


class OSQPBackend(QPBackend):
    """The osqp API directly: set up once, update q/l/u only, warm start, polish.

    Tolerances: eps 1e-6 on the O(1)-scaled problem. When constraints are active, polishing
    (solve the KKT system of the detected active set) makes the answer exact to round-off; when
    none is active the ADMM answer is within eps of the optimum on the scaled problem (in N:
    eps times the input unit, tau_limit under the default weight scaling).
    Tighter eps costs extra ADMM iterations without changing the active set.

    Output: OSQP >= 1.0 prints "Polishing not needed - no active set detected" from C on every
    polished solve without active constraints, ignoring verbose=False, so each solve runs with
    file descriptor 1 pointed at /dev/null (a small cost per solve; not thread-safe with other
    C-level output).
    """

    backend = "osqp"
    solvers = ("osqp",)
    description = "the osqp API directly: update q, l, u; warm start; polishing"
    EPS = 1e-6

    def _build(self) -> None:
        import osqp
        from scipy import sparse

        self._prob = osqp.OSQP()
        with quiet_fds():
            self._prob.setup(
                P=sparse.csc_matrix(np.triu(self.P)),
                q=self.q.copy(),
                A=sparse.csc_matrix(self.A),
                l=self.l.copy(),
                u=self.u.copy(),
                verbose=False,
                eps_abs=self.EPS,
                eps_rel=self.EPS,
                max_iter=20000,
                polishing=True,
                polish_refine_iter=3,
                warm_starting=True,
            )
        self._solved = int(osqp.SolverStatus.OSQP_SOLVED)
        # The extension object behind the public wrapper: `OSQP.update` clips every vector to
        # +-OSQP_INFTY and `OSQP.solve` copies ~20 info fields into a namespace per call, which
        # together cost more than the solve. The same C calls without that, when available;
        # its `info` and `solution` are live views, fetched once.
        core = getattr(self._prob, "_solver", None)
        if core is not None and hasattr(core, "update_data_vec"):
            self._core, self._info, self._sol = core, core.info, core.solution
        else:  # pragma: no cover - a future osqp without the extension attribute
            self._core = None
        self._x = np.zeros(self.n)
        self._devnull = os.open(os.devnull, os.O_WRONLY)

    def warm_start(self, x: np.ndarray) -> None:
        """OSQP's primal warm start (it warm-starts from its last answer anyway)."""
        if self._core is not None:
            self._core.warm_start(x=np.ascontiguousarray(x, dtype=float), y=None)
        else:  # pragma: no cover
            self._prob.warm_start(x=x)

    def __del__(self) -> None:
        fd = getattr(self, "_devnull", None)
        if fd is not None:
            with contextlib.suppress(OSError):
                os.close(fd)

    def _solve(self) -> tuple[np.ndarray, bool, int | None]:
        saved = os.dup(1)
        os.dup2(self._devnull, 1)
        try:
            if self._core is not None:
                self._core.update_data_vec(q=self.q, l=self.l, u=self.u)
                self._core.solve()
                info = self._info
                ok = info.status_val == self._solved
                t_ns = int(info.run_time * 1e9)
                x = self._sol.x
            else:  # pragma: no cover
                self._prob.update(q=self.q, l=self.l, u=self.u)
                res = self._prob.solve(raise_error=False)
                ok = res.info.status_val == self._solved
                t_ns = int(res.info.run_time * 1e9)
                x = res.x
        finally:
            os.dup2(saved, 1)
            os.close(saved)
        if not ok or x is None:
            return self._x, False, t_ns
        return x, True, t_ns


# --- qpsolvers --------------------------------------------------------------------------------


_QPSOLVERS_TOL: dict[str, dict[str, Any]] = {
    "daqp": {},
    "quadprog": {},
    # interior-point / proximal solvers stop on residuals that allow ~1e-6 errors here unless the
    # duality gap is checked too
    "proxqp": {
        "eps_abs": 1e-10,
        "eps_rel": 0.0,
        "check_duality_gap": True,
        "eps_duality_gap_abs": 1e-10,
        "eps_duality_gap_rel": 0.0,
    },
    "piqp": {
        "eps_abs": 1e-11,
        "eps_rel": 1e-11,
        "eps_duality_gap_abs": 1e-11,
        "eps_duality_gap_rel": 1e-11,
    },
    "clarabel": {"tol_gap_abs": 1e-10, "tol_gap_rel": 1e-10, "tol_feas": 1e-10},
}


class QpsolversBackend(QPBackend):
    """qpsolvers' `solve_problem` with l <= A x <= u as G = [A; -A], h = [u; -l]."""

    backend = "qpsolvers"
    solvers = ("daqp", "quadprog", "proxqp", "piqp", "clarabel")
    exact_solvers = frozenset({"daqp", "quadprog"})
    description = "qpsolvers' solve_problem, converted on every call (the careless baseline)"

    def _build(self) -> None:
        from qpsolvers import Problem

        self._G = np.vstack([self.A, -self.A])
        self._h = np.zeros(2 * self.m)
        P, G = self.P, self._G
        if self.solver == "clarabel":  # it takes CSC only (qpsolvers would convert every call)
            from scipy import sparse

            P, G = sparse.csc_matrix(P), sparse.csc_matrix(G)
        self._problem = Problem(P, self.q.copy(), G, self._h)
        self._kwargs = dict(_QPSOLVERS_TOL[self.solver])
        self._x = np.zeros(self.n)

    def _solve(self) -> tuple[np.ndarray, bool, int | None]:
        from qpsolvers import solve_problem

        self._problem.q = self.q.copy()
        self._h[: self.m] = self.u
        self._h[self.m :] = -self.l
        self._problem.h = self._h
        sol = solve_problem(self._problem, solver=self.solver, verbose=False, **self._kwargs)
        t = getattr(sol, "solve_time", None)
        t_ns = None if t is None else int(t * 1e9)
        if not sol.found or sol.x is None:
            return self._x, False, t_ns
        return np.asarray(sol.x), True, t_ns


# --- cvxpy ------------------------------------------------------------------------------------


_CVXPY_TOL: dict[str, dict[str, Any]] = {
    "CLARABEL": {"tol_gap_abs": 1e-10, "tol_gap_rel": 1e-10, "tol_feas": 1e-10},
    "OSQP": {"eps_abs": 1e-10, "eps_rel": 1e-10, "max_iter": 20000, "polishing": True},
    "PIQP": dict(_QPSOLVERS_TOL["piqp"]),
    "DAQP": {},
}


class CvxpyBackend(QPBackend):
    """The readable reference: the same QP written in cvxpy with Parameters (DPP, compiled once)."""

    backend = "cvxpy"
    solvers = ("CLARABEL", "OSQP", "PIQP", "DAQP")
    exact_solvers = frozenset({"DAQP"})
    description = "cvxpy Parameters (DPP, compiled once): the readable reference formulation"

    def _build(self) -> None:
        import cvxpy as cp

        x = cp.Variable(self.n)
        self._qp = cp.Parameter(self.n)
        self._lp = cp.Parameter(self.m)
        self._up = cp.Parameter(self.m)
        objective = cp.Minimize(0.5 * cp.quad_form(x, cp.psd_wrap(self.P)) + self._qp @ x)
        constraints = [self.A @ x >= self._lp, self.A @ x <= self._up]
        self._problem = cp.Problem(objective, constraints)
        if not self._problem.is_dpp():  # pragma: no cover - a formulation error, not user input
            raise QPError("cvxpy formulation is not DPP")
        self._var = x
        self._kwargs = dict(_CVXPY_TOL[self.solver])
        self._x = np.zeros(self.n)
        self._optimal = {cp.OPTIMAL}

    def _solve(self) -> tuple[np.ndarray, bool, int | None]:
        import cvxpy as cp

        self._qp.value = self.q.copy()
        self._lp.value = self.l.copy()
        self._up.value = self.u.copy()
        try:
            with quiet_fds():  # OSQP prints from C despite verbose=False (see OSQPBackend)
                self._problem.solve(solver=self.solver, verbose=False, **self._kwargs)
        except cp.error.SolverError:
            return self._x, False, None
        stats = self._problem.solver_stats
        t = getattr(stats, "solve_time", None) if stats is not None else None
        t_ns = int(t * 1e9) if t else None  # some interfaces report 0: not a measurement
        if self._problem.status not in self._optimal or self._var.value is None:
            return self._x, False, t_ns
        return np.asarray(self._var.value), True, t_ns


# --- numpy closed form ------------------------------------------------------------------------


class NumpyBackend(QPBackend):
    """x = -P^-1 q (precomputed); success only if l <= A x <= u holds (then it is optimal)."""

    backend = "numpy"
    solvers = ("unconstrained",)
    for_control = False
    description = "the unconstrained minimiser; fails whenever a limit binds (a test helper)"
    exact = True

    def _build(self) -> None:
        self._gain = -np.linalg.inv(self.P)
        self._x = np.zeros(self.n)

    def _solve(self) -> tuple[np.ndarray, bool, int | None]:
        t0 = time.perf_counter_ns()
        np.dot(self._gain, self.q, out=self._x)
        ok = self.feasible(self._x)
        return self._x, ok, time.perf_counter_ns() - t0


# --- the registry: adding a backend = one class above + one line here ---------------------------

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
