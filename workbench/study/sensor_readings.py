"""What the controller is given, read three ways the paper leaves open, each an `Experiment` of
the paper's noise cases at the paper's seeds (data only; the report's "Reproducing the paper"
section renders them):

- Position. Section 1: the on-board sensors "feed the positional AUV controller with velocity
  information from which the traveled distance is derived" (dead reckoning, our default), and
  section 3.3 step 4 derives eta_hat from v_hat by eq. (21). But Figure 2 draws a feedback of
  eta_hat(k) from "Kinematics" next to the sensors and Table 6 calls the MPC "state feedback"
  with Nx = 6 (position in the state). Read as measured, the controller gets a fix of eta(k)
  (with position_sigma = 0: an ideal sensor; realizable with an acoustic position fix at some
  noise level, not at zero); read as one step, eta_hat(k) = eta(k-1) + T J v_hat(k-1) (a fix of
  the last step propagated by the law's own velocity estimate). Every law and the MPC.
- Eq. (46) literally: the ensemble's observation Z_i(k) = H_o v(k) + zeta_i(k) with Table 1's
  real velocity v(k): the filter sees the true velocity plus its own perturbations of variance
  R. Not realizable (no sensor returns the true velocity); run for every N of Table 3.
- Process noise as eq. (42) and (44) have it: v(k) driven by N(0, Q) per step, the variance the
  filter's forecast draws (process_noise = per_step), beside the existing modes.
"""

from __future__ import annotations

from workbench.sim.registry import ControllerSpec
from workbench.study.experiments import (
    CASES,
    ENSEMBLES,
    Cell,
    Experiment,
    Plan,
    enkf_spec,
    mpc_spec,
    paper_row,
)

POSITIONS = ("dead_reckoned", "measured", "one_step")
POSITION_LABELS = {
    "dead_reckoned": "dead-reckoned",
    "measured": "measured (true eta(k))",
    "one_step": "one step: eta(k-1) + T J v_hat(k-1)",
}


def _laws(plan: Plan) -> list[tuple[ControllerSpec, str]]:
    """Table 5's three controllers, with the paper row each is compared with."""
    return [
        (plan.spec("linear", "Linear (PD)", form="pd"), "linear"),
        (plan.spec("tdc", "TDC", estimator="raw"), "tdc"),
        (enkf_spec(plan, 100), "enkf_tde"),
    ]


def _position_cells(
    plan: Plan,
    scenario: str,
    table: str,
    laws: list[tuple[ControllerSpec, str]],
    unavailable: dict[str, str] | None = None,
) -> tuple[Cell, ...]:
    """Position reading x law x noise case: `scenario` names the built-in by case ("{c}"),
    `table` the paper table each row is compared with, `unavailable` a law's reason, if any."""
    reasons = unavailable or {}
    return tuple(
        Cell(
            {"position": POSITION_LABELS[pos], "controller": spec.display, "case": c},
            plan.scenario(scenario.format(c=c), position=pos),
            spec,
            plan.seeds,
            paper_row(table, name, c),
            unavailable=reasons.get(name, ""),
        )
        for pos in POSITIONS
        for spec, name in laws
        for c in CASES
    )


def sensor_experiments(plan: Plan) -> list[Experiment]:
    seeds = plan.seeds
    out = [
        Experiment(
            "reading_position",
            "Position: dead-reckoned vs measured vs one step (Table 5's controllers)",
            "Table 5 (Table 3 for EnKF-TDE)",
            "rms",
            _position_cells(plan, "paper-case{c}", "table5", _laws(plan)),
            paper_rms="not stated (EnKF-TDE: steady state, Table 3)",
            note="Measured: the controller's position estimate is the true eta(k) (an ideal "
            "position sensor). One step: eta(k-1) + T J v_hat(k-1). Dead-reckoned rows are the "
            "tables' own runs. Supported by Figure 2 and Table 6 ('state feedback', Nx = 6); "
            "section 1 and eq. (21) support dead reckoning.",
            part="reading",
        )
    ]
    mpc_reason = plan.mpc_unavailable
    specs7 = [(mpc_spec(plan), "mpc"), (enkf_spec(plan, 100), "enkf_tde")]
    out.append(
        Experiment(
            "reading_position_mpc",
            "Position for Table 7: the state-feedback MPC and EnKF-TDE, 80-s runs",
            "Table 7",
            "rms",
            _position_cells(plan, "paper-case{c}-mpc", "table7", specs7, {"mpc": mpc_reason}),
            paper_rms="steady state (stated)",
            note="Table 6's MPC is 'state feedback' with Nx = 6: the position is in its state, "
            "which dead reckoning only estimates.",
            part="reading",
        )
    )
    out.append(
        Experiment(
            "reading_eq46",
            "Eq. (46) read literally: the EnKF observes the true velocity plus its own "
            "perturbations (not realizable)",
            "Table 3",
            "rms",
            tuple(
                Cell(
                    {"N": n, "case": c},
                    plan.scenario(f"paper-case{c}", measurement="true"),
                    enkf_spec(plan, n),
                    seeds,
                    paper_row("table3", "enkf_tde", c, n),
                )
                for n in ENSEMBLES
                for c in CASES
            ),
            paper_rms="steady state (stated)",
            note="Z_i(k) = H_o v(k) + zeta_i(k) with the real v(k) of Table 1: the sensor's "
            "noise never reaches the filter, which still assumes R. No real filter has v(k); "
            "its rows show what the paper's numbers would be under this reading, and whether "
            "they shrink with N (Table 3's do not).",
            part="reading",
        )
    )
    return out
