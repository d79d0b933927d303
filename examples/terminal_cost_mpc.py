"""A plug-in MPC built only from the public toolkit (imported from controllers.api): the paper's
condensed MPC plus a terminal weight from the discrete Riccati equation, fed the raw measured
velocity.

Worked example of docs/mpc.md. Check and run it with
    python -m workbench check-controller examples/terminal_cost_mpc.py:TerminalCostMPC
    python -m workbench run --scenario paper-case1 \
        --controller examples/terminal_cost_mpc.py:TerminalCostMPC

Every Ts it solves, for x = [eta_hat; v_hat] (dead-reckoned position, measured velocity),
    min ||Y - Yd||^2_qc + ||dU||^2_rw + e_Np' S e_Np   s.t.  |tau_j| <= tau_limit,
with S the Riccati cost-to-go of the Ts model (position weight qc, force weight rw): a shorter
horizon than the paper's costs about what an infinite one would while no limit binds.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

# a plug-in imports only from the public API (controllers.api), the MPC toolkit included
from controllers.api import (
    AxisModel,
    ControlContext,
    ControllerError,
    DeadReckoning,
    Observation,
    PredictiveController,
    QPError,
    condense,
    dare_terminal_weight,
    discretise,
    make_options,
    require,
    resolve_solver,
)


@dataclass(frozen=True)
class TerminalCostOptions:
    ts: float = 0.2  # decision period, s (a multiple of T)
    horizon: int = 5  # Np, predicted positions
    control_horizon: int = 2  # Nc, input moves (held after)
    tau_limit: float = 300.0  # N, its own thrust limit (the scenario's tau_max if smaller)
    qc: float = 0.1  # 1/m^2 on predicted position error
    rc: float = 1.0  # on (move / tau_limit)^2
    backend: str = "casadi"
    solver: str = ""

    def validate(self, owner: str) -> None:
        require(0.0 < self.ts <= 10.0, owner, "ts", self.ts, "(0, 10] s")
        require(1 <= self.horizon <= 100, owner, "horizon", self.horizon, "1..100")
        nc = self.control_horizon
        require(1 <= nc <= self.horizon, owner, "control_horizon", nc, "1..horizon")
        require(0.0 < self.tau_limit < 1e9, owner, "tau_limit", self.tau_limit, "(0, 1e9) N")
        require(0.0 < self.qc <= 1e6, owner, "qc", self.qc, "(0, 1e6]")
        require(0.0 < self.rc <= 1e6, owner, "rc", self.rc, "(0, 1e6]")
        try:
            resolve_solver(self.backend, self.solver)
        except QPError as exc:
            raise ControllerError(f"{owner}: option {exc}") from None


class TerminalCostMPC(PredictiveController):
    """Condensed MPC with a Riccati terminal weight (nominal model, raw velocity)."""

    name = "terminal_cost_mpc"
    options_class = TerminalCostOptions
    needs_nominal_model = True  # always: it predicts with the nominal model

    def __init__(self, **options: object) -> None:
        super().__init__()
        self.options = make_options(TerminalCostOptions, options, f"controller {self.name}")
        self.tau_limit = self.options.tau_limit
        self.dead_reckoning = DeadReckoning()

    def reset(self, ctx: ControlContext) -> None:
        o = self.options
        self.setup_decisions(ctx, o.ts, f"controller {self.name}")
        model = AxisModel.from_nominal(ctx.nominal)
        self.tau_limit = limit = float(min(o.tau_limit, np.min(ctx.tau_max)))
        J = ctx.rotation()
        rw = o.rc / o.tau_limit**2
        S = dare_terminal_weight(model, J, o.ts, o.qc, rw)
        Ad, Bd, cd = discretise(model, J, o.ts)
        qp = condense(
            Ad, Bd, cd, o.ts, o.horizon, o.control_horizon, o.qc, rw, limit, terminal=S, J=J
        )
        self.setup_qp(qp, o.backend, o.solver)
        self.dead_reckoning.reset(ctx)
        self._tau = np.zeros(3)

    def step(self, obs: Observation) -> np.ndarray:
        v_hat = np.asarray(obs.z, float)  # the raw measurement: no filter
        if self.is_decision():
            z, at = self.z, self.layout.slice
            z[at("eta")] = self.dead_reckoning.eta_hat
            z[at("v")] = v_hat
            z[at("tau_prev")] = self._tau
            z[at("eta_r")], z[at("v_r")], z[at("a_r")] = obs.eta_r, obs.v_r, obs.a_r
            tau = np.array(self.decide(self._tau.tolist()))
            self._tau = np.clip(tau, -self.tau_limit, self.tau_limit)
        self.advance()
        self.dead_reckoning.advance(v_hat)
        return self._tau.copy()
