"""The numpy backend: the unconstrained minimiser, a test helper and the closed-form check
(registered in `controllers.qp_backends`)."""

from __future__ import annotations

import time

import numpy as np

from controllers.qp_base import QPBackend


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
