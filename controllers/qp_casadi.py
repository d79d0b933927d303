"""The casadi backend: a `conic` Function built once and evaluated through `Function.buffer()`
on bound numpy arrays (registered in `controllers.qp_backends`)."""

from __future__ import annotations

import time
from typing import Any

import numpy as np

from controllers.qp_base import QPBackend, quiet_fds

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
