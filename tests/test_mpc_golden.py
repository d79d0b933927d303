"""The built-in MPC, rebuilt from the public toolkit, gives the commands it gave, bit for bit.

Golden values recorded from the MPC before it was rebuilt on `controllers.mpc_toolkit`: a 6-s
closed loop of paper case 1 (the 5 m heave step drives the limit at the start), seed 1, per QP
backend and solver, both bookkeeping implementations, both prediction models. Each entry is the
sum of every command and the last command, as float.hex, and the number of failed solves (the
numpy backend fails whenever a limit binds, so its runs exercise the fallback to the previous plan).
Bit for bit on the platform they were recorded on: BLAS may choose other kernels on another CPU.
The EnKF entry was re-recorded when the filter's moments were compiled (controllers.enkf_kernel:
its sums run in member order, no longer in BLAS's, so its gains moved by rounding).
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from controllers.mpc import MPCController
from workbench.sim.runner import run
from workbench.sim.scenario import builtin_scenario

# (backend, solver, implementation, prediction_model, estimator): (sum, last command, failures)
GOLDEN = {
    ("casadi", "daqp", "fast", "nominal", "kf"): (
        "0x1.521da3e1fa650p+18",
        ("0x1.bf8df2ceb389dp+4", "0x1.724caaa16eae0p+6", "0x1.2f65f6469861bp+7"),
        0,
    ),
    ("casadi", "qpoases", "fast", "nominal", "kf"): (
        "0x1.521da3e1fa650p+18",
        ("0x1.bf8df2ceb38aep+4", "0x1.724caaa16eae0p+6", "0x1.2f65f6469861dp+7"),
        0,
    ),
    ("casadi", "qrqp", "fast", "nominal", "kf"): (
        "0x1.521da3e1fa650p+18",
        ("0x1.bf8df2ceb389dp+4", "0x1.724caaa16eadfp+6", "0x1.2f65f6469861ep+7"),
        0,
    ),
    ("casadi", "osqp", "fast", "nominal", "kf"): (
        "0x1.521da3e1fa650p+18",
        ("0x1.bf8df2ceb38a8p+4", "0x1.724caaa16eadfp+6", "0x1.2f65f6469861bp+7"),
        0,
    ),
    ("osqp", "osqp", "fast", "nominal", "kf"): (
        "0x1.521da3e47e101p+18",
        ("0x1.bf8df2ce6f7b5p+4", "0x1.724caab005517p+6", "0x1.2f65f6897db78p+7"),
        0,
    ),
    ("qpsolvers", "daqp", "fast", "nominal", "kf"): (
        "0x1.521da3e1fa650p+18",
        ("0x1.bf8df2ceb389fp+4", "0x1.724caaa16eae0p+6", "0x1.2f65f6469861dp+7"),
        0,
    ),
    ("qpsolvers", "quadprog", "fast", "nominal", "kf"): (
        "0x1.521da3e1fa650p+18",
        ("0x1.bf8df2ceb389ap+4", "0x1.724caaa16eae0p+6", "0x1.2f65f6469861bp+7"),
        0,
    ),
    ("qpsolvers", "proxqp", "fast", "nominal", "kf"): (
        "0x1.521da3e1f8128p+18",
        ("0x1.bf8df2ceb2276p+4", "0x1.724caaa17be6cp+6", "0x1.2f65f646df15ep+7"),
        0,
    ),
    ("qpsolvers", "piqp", "fast", "nominal", "kf"): (
        "0x1.521da3e1e65edp+18",
        ("0x1.bf8df2ceb0df5p+4", "0x1.724caaa2c958cp+6", "0x1.2f65f64640f76p+7"),
        0,
    ),
    ("qpsolvers", "clarabel", "fast", "nominal", "kf"): (
        "0x1.521da3e173bd2p+18",
        ("0x1.bf8df2ce674e3p+4", "0x1.724caaaa10e52p+6", "0x1.2f65f6450e3d4p+7"),
        0,
    ),
    ("cvxpy", "CLARABEL", "fast", "nominal", "kf"): (
        "0x1.521da3e1a0d7cp+18",
        ("0x1.bf8df2cee4a49p+4", "0x1.724caaad33c29p+6", "0x1.2f65f6460b4e0p+7"),
        0,
    ),
    ("cvxpy", "OSQP", "fast", "nominal", "kf"): (
        "0x1.521da3e1fa657p+18",
        ("0x1.bf8df2ceb3896p+4", "0x1.724caaa16eb4fp+6", "0x1.2f65f64698737p+7"),
        0,
    ),
    ("cvxpy", "PIQP", "fast", "nominal", "kf"): (
        "0x1.521da3e1e65edp+18",
        ("0x1.bf8df2ceb0de3p+4", "0x1.724caaa2c9593p+6", "0x1.2f65f64640f76p+7"),
        0,
    ),
    ("cvxpy", "DAQP", "fast", "nominal", "kf"): (
        "0x1.521da3e1fa650p+18",
        ("0x1.bf8df2ceb389ap+4", "0x1.724caaa16eae0p+6", "0x1.2f65f64698615p+7"),
        0,
    ),
    ("numpy", "unconstrained", "fast", "nominal", "kf"): (
        "0x0.0p+0",
        ("0x0.0p+0", "0x0.0p+0", "0x0.0p+0"),
        30,
    ),
    ("numpy", "unconstrained", "reference", "nominal", "kf"): (
        "0x0.0p+0",
        ("0x0.0p+0", "0x0.0p+0", "0x0.0p+0"),
        30,
    ),
    ("casadi", "daqp", "reference", "nominal", "kf"): (
        "0x1.521da3e1fa650p+18",
        ("0x1.bf8df2ceb389dp+4", "0x1.724caaa16eae0p+6", "0x1.2f65f6469861bp+7"),
        0,
    ),
    ("casadi", "daqp", "fast", "mrb", "raw"): (
        "0x1.2ee8bb74bfb6bp+18",
        ("0x1.9489b04a40e3cp+7", "0x1.013085ead34cfp+7", "0x1.596983b59bbbap+6"),
        0,
    ),
    ("casadi", "daqp", "reference", "mrb", "enkf"): (
        "0x1.0a3f4e5cc616ep+18",
        ("0x1.3bc262832e3dap+5", "0x1.ad1b0cad90c9dp+6", "-0x1.71630eeef7898p+2"),
        0,
    ),
}


@pytest.mark.parametrize("key", list(GOLDEN), ids=["-".join(k) for k in GOLDEN])
def test_closed_loop_equals_the_recorded_run(key):
    backend, solver, implementation, prediction_model, estimator = key
    total, last, failures = GOLDEN[key]
    sc = replace(builtin_scenario("paper-case1-mpc"), duration=6.0, steady_start=3.0)
    ctrl = MPCController(
        backend=backend,
        solver=solver,
        implementation=implementation,
        prediction_model=prediction_model,
        estimator=estimator,
    )
    trace = run(sc, ctrl, seed=1)
    assert trace.status == "ok"
    assert float(np.sum(trace.tau)).hex() == total
    assert tuple(float(x).hex() for x in trace.tau[-1]) == last
    assert ctrl.info()["solver_failures"] == failures
