"""The qpsolvers backend: `solve_problem`, converted on every call (the careless baseline;
registered in `controllers.qp_backends`)."""

from __future__ import annotations

from typing import Any

import numpy as np

from controllers.qp_base import QPBackend

QPSOLVERS_TOL: dict[str, dict[str, Any]] = {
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
        self._kwargs = dict(QPSOLVERS_TOL[self.solver])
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
