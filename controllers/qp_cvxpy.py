"""The cvxpy backend: Parameters q, l, u (DPP, compiled once), the readable reference
formulation (registered in `controllers.qp_backends`)."""

from __future__ import annotations

from typing import Any

import numpy as np

from controllers.qp_base import QPBackend, QPError, quiet_fds
from controllers.qp_qpsolvers import QPSOLVERS_TOL

_CVXPY_TOL: dict[str, dict[str, Any]] = {
    "CLARABEL": {"tol_gap_abs": 1e-10, "tol_gap_rel": 1e-10, "tol_feas": 1e-10},
    "OSQP": {"eps_abs": 1e-10, "eps_rel": 1e-10, "max_iter": 20000, "polishing": True},
    "PIQP": dict(QPSOLVERS_TOL["piqp"]),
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
