"""The OSQP backend: the osqp API directly, `setup` once, per call only `update(q, l, u)`
(registered in `controllers.qp_backends`)."""

from __future__ import annotations

import contextlib
import os

import numpy as np

from controllers.qp_base import QPBackend, quiet_fds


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
