"""The paper's tables and figures as data: each an `Experiment`, a list of `Cell`s
(scenario x controller spec x seeds). Nothing here runs anything (`workbench.study.tasks` does).

One run = (scenario digest, controller spec key, seed). Cells of different experiments that name
the same run share it (Table 3's N = 100 cells, Table 5's EnKF-TDE cells and Figure 4 are the same
runs), so every number in the report about that run is the same number.

The readings the paper leaves open are experiments too, in `workbench.study.readings`. The
beyond-the-paper grids live in `workbench.study.beyond_grids` (`experiments(plan: Plan) ->
list[Experiment]`, using `plan.seeds`, `plan.quick`, `plan.scenario(...)`, `plan.spec(...)`, with
`part="beyond"`); `workbench.study.catalog` lists both, and the report renders
`workbench.report.beyond_analysis.section(results)` (see `workbench.report.sections`).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from controllers.qp_backends import backend_names
from workbench.sim.registry import ControllerSpec, merge_options
from workbench.sim.scenario import Scenario, builtin_scenario

CASES = (1, 2, 3)
ENSEMBLES = (50, 100, 200)
SAMPLING_TIMES = (0.01, 0.02, 0.05, 0.1)
DEFAULT_MPC_BACKEND = "casadi"  # controllers.mpc's own default
MPC_BACKENDS = backend_names(for_control=True)  # "numpy" is a test helper, not an MPC
QUICK_FACTOR = 0.1  # --quick: durations x 0.1 (100 s -> 10 s), steady window from half the run
TIMING_SEEDS = 5  # seeds of the extra MPC backends in Table 8 (a timing, not an RMS)
KINDS = ("rms", "run_time", "step_time", "tracking")


@dataclass(frozen=True)
class Cell:
    """One row group of a table: a scenario, a controller spec and the seeds it runs on.

    `labels` are the row labels in order (e.g. {"controller": "TDC", "case": 1});
    `paper` filters `paper_tables.csv` (table, controller, noise_case, ensemble_N, sampling_T_s)
    to the paper's value(s) for this cell, or is None; `traced` asks for the first seed's
    downsampled trace (figures), `trace_all` for every seed's; `unavailable` is a reason when
    the cell cannot run at all.
    """

    labels: dict[str, Any]
    scenario: Scenario
    spec: ControllerSpec
    seeds: tuple[int, ...]
    paper: dict[str, Any] | None = None
    traced: bool = False
    unavailable: str = ""
    trace_all: bool = False  # with `traced`: keep every seed's trace (metrics from traces)


@dataclass(frozen=True)
class Figure:
    """A figure an experiment declares: `draw` names the report's drawing function
    (`workbench.report.experiment_figures.DRAWERS`), `file` the SVG's name (a prefix where the
    drawing makes one file per case), `title` and `caption` what the page says."""

    draw: str
    file: str
    title: str
    caption: str


# the parts of a report section an experiment can be shown in
PARTS = ("paper", "reading", "beyond", "study", "fit")


@dataclass(frozen=True)
class Experiment:
    """A table or figure: `kind` says how cells are summarised (see KINDS)."""

    name: str
    title: str
    paper_ref: str
    kind: str
    cells: tuple[Cell, ...]
    paper_rms: str = ""  # which RMS the paper states for its numbers
    note: str = ""
    part: str = "paper"  # which part of its study's report section shows it (PARTS)
    verdict: bool = True  # count its paper values in "what reproduces" (False: for scale only)
    timed: bool = False  # its cells get the serial timing pass (kinds run_time, step_time always)
    figures: tuple[Figure, ...] = ()  # drawn by the report's figure of that name
    # a hidden reference beside its study (holding zero force): never a compared controller,
    # so not in the actuator-limits table either (a law that commands nothing has no limit)
    reference: bool = False

    def __post_init__(self) -> None:
        if self.part not in PARTS:
            raise ValueError(f"experiment {self.name}: part={self.part!r}; allowed {PARTS}")


def shortened(sc: Scenario) -> Scenario:
    """The quick-mode scenario: duration x QUICK_FACTOR (at least two steps of T, never longer
    than the scenario), steady window at most the second half."""
    steps = min(sc.n_steps, max(2, round(sc.duration * QUICK_FACTOR / sc.T)))
    duration = steps * sc.T
    steady = min(sc.steady_start, duration / 2, duration - sc.T)
    return sc.with_(duration=duration, steady_start=steady)


@dataclass(frozen=True)
class Plan:
    """What the user asked for: seeds, quick mode, extra controllers and option overrides."""

    seeds: tuple[int, ...] = tuple(range(20))
    beyond_seeds: int = 5  # the beyond-the-paper grids use the first this many seeds
    quick: bool = False
    extra: tuple[ControllerSpec, ...] = ()
    options: dict[str, dict[str, Any]] = field(default_factory=dict)  # [controllers.NAME]
    mpc_unavailable: str = ""  # why controllers.mpc cannot be used ('' = it can)

    def scenario(self, name: str, **changes: Any) -> Scenario:
        """A built-in scenario, shortened in quick mode (steady window = second half)."""
        sc = builtin_scenario(name)
        if changes:
            sc = sc.with_(**changes)
        return shortened(sc) if self.quick else sc

    def spec(self, name: str, label: str, **explicit: Any) -> ControllerSpec:
        """A controller spec: the config's options for `name`, then the experiment's own
        (estimator_options merged key by key)."""
        return ControllerSpec(name, merge_options(self.options.get(name, {}), explicit), label)


def enkf_spec(plan: Plan, n: int = 100, label: str = "", **estimator: Any) -> ControllerSpec:
    """EnKF-TDE with an ensemble of n (and other options of its EnKF): one spec key for every
    experiment that runs it, so they share its runs."""
    options = {"estimator_options": {"n_ensemble": n, **estimator}}
    return plan.spec("enkf_tde", label or f"EnKF-TDE (N={n})", **options)


PAPER_COMPARISON_N = 100  # the ensemble the paper uses for EnKF-TDE in Tables 5, 7 and 8


def paper_row(
    table: str, controller: str, case: int | None, n: int | None = None
) -> dict[str, Any]:
    """Which row of the paper's data a cell is compared with (EnKF-TDE: N = 100 unless given)."""
    if n is None and controller == "enkf_tde":
        n = PAPER_COMPARISON_N
    return {"table": table, "controller": controller, "noise_case": case, "ensemble_N": n}


def _extras(plan: Plan, taken: list[ControllerSpec]) -> list[ControllerSpec]:
    """Drop-in controllers not already in an experiment (same spec key = same controller)."""
    keys = {s.key() for s in taken}
    return [s for s in plan.extra if s.key() not in keys]


def mpc_spec(plan: Plan, backend: str | None = None) -> ControllerSpec:
    opts = dict(plan.options.get("mpc", {}))
    if backend is not None:
        opts["backend"] = backend
        opts.pop("solver", None)
    opts.setdefault("backend", DEFAULT_MPC_BACKEND)  # explicit: one spec key per backend
    label = f"MPC ({opts['backend']}" + (f"/{opts['solver']})" if opts.get("solver") else ")")
    return ControllerSpec("mpc", opts, label)


def paper_experiments(plan: Plan) -> list[Experiment]:
    """Tables 3, 4, 5, 7, 8 and Figures 4-8 of the paper."""
    seeds = plan.seeds
    out: list[Experiment] = []

    t3 = tuple(
        Cell(
            {"N": n, "case": c},
            plan.scenario(f"paper-case{c}"),
            enkf_spec(plan, n),
            seeds,
            paper_row("table3", "enkf_tde", c, n),
            traced=True,
        )
        for n in ENSEMBLES
        for c in CASES
    )
    out.append(
        Experiment(
            "table3",
            "EnKF-TDE RMS error vs ensemble size N (T = 0.01 s)",
            "Table 3 / Figure 6",
            "rms",
            t3,
            paper_rms="steady state (stated in the caption)",
            figures=(
                Figure(
                    "3d_per_case",
                    "fig6_ensemble",
                    "Figure 6: ensemble size N",
                    "Figure 6: 3D tracking per N and case",
                ),
            ),
        )
    )
    out.append(
        Experiment(
            "table4",
            "EnKF-TDE whole-run computation time vs N",
            "Table 4",
            "run_time",
            tuple(
                Cell(
                    c.labels,
                    c.scenario,
                    c.spec,
                    seeds,
                    paper_row("table4", "enkf_tde", c.labels["case"], c.labels["N"]),
                )
                for c in t3
            ),
            note="Paper: MATLAB time of the modified EnKF over a 100-s run. Ours: the sum of "
            "controller.step times (law + EnKF) over the run, and the whole run's wall time "
            "(plant included) beside it.",
        )
    )

    base5 = [
        plan.spec("linear", "Linear (PD)", form="pd"),
        plan.spec("tdc", "TDC", estimator="raw"),
        enkf_spec(plan, 100),
    ]
    specs5 = base5 + _extras(plan, base5)
    paper5 = {"linear": "linear", "tdc": "tdc", "enkf_tde": "enkf_tde"}
    t5 = tuple(
        Cell(
            {"controller": s.display, "case": c},
            plan.scenario(f"paper-case{c}"),
            s,
            seeds,
            paper_row("table5", paper5[s.name], c) if s in base5 else None,
            traced=True,
        )
        for s in specs5
        for c in CASES
    )
    out.append(
        Experiment(
            "table5",
            "RMS error of the linear controller, TDC and EnKF-TDE",
            "Table 5 / Figure 7",
            "rms",
            t5,
            paper_rms="not stated (its EnKF-TDE rows repeat Table 3, stated as steady state)",
            figures=(
                Figure(
                    "errors_per_case",
                    "fig7_errors",
                    "Figure 7: tracking errors",
                    "Figure 7: tracking error vs time",
                ),
                Figure(
                    "3d_per_case",
                    "fig7_3d",
                    "Figure 7: 3D tracking",
                    "Figure 7: 3D tracking per controller",
                ),
            ),
        )
    )
    out.append(
        Experiment(
            "fig4",
            "EnKF-TDE position tracking, noise cases 1-3 (N = 100)",
            "Figure 4",
            "tracking",
            tuple(
                Cell(
                    {"case": c},
                    plan.scenario(f"paper-case{c}"),
                    enkf_spec(plan),
                    seeds,
                    traced=True,
                )
                for c in CASES
            ),
            figures=(Figure("tracking_per_cell", "fig4", "Figure 4", "Figure 4"),),
        )
    )
    out.append(
        Experiment(
            "fig5",
            "EnKF-TDE vs sampling time T (noise case 1, N = 100)",
            "Figure 5",
            "rms",
            tuple(
                Cell(
                    {"T": T}, plan.scenario("paper-case1", T=T), enkf_spec(plan), seeds, traced=True
                )
                for T in SAMPLING_TIMES
            ),
            note="The paper shows only 3D plots; the RMS per T is ours.",
            figures=(
                Figure(
                    "3d_per_sampling_time",
                    "fig5_sampling",
                    "Figure 5: sampling time, case 1",
                    "Figure 5: 3D tracking per T",
                ),
            ),
        )
    )

    mpc_reason = plan.mpc_unavailable
    base7 = [mpc_spec(plan), enkf_spec(plan, 100)]
    specs7 = base7 + _extras(plan, base7)
    t7 = tuple(
        Cell(
            {"controller": s.display, "case": c},
            plan.scenario(f"paper-case{c}-mpc"),
            s,
            seeds,
            paper_row("table7", s.name, c) if s in base7 else None,
            traced=True,
            unavailable=mpc_reason if s.name == "mpc" else "",
        )
        for s in specs7
        for c in CASES
    )
    out.append(
        Experiment(
            "table7",
            "MPC vs EnKF-TDE, 80-s runs",
            "Table 7 / Figure 8",
            "rms",
            t7,
            paper_rms="steady state (stated)",
            note="Table 6 gives Qc = 0.1 I10x10, but Np = 10 predicted positions of 3 axes are "
            "30 outputs: our MPC weights all 30 by 0.1. Its weights have no units, and the unit "
            "of an input move in Rc (the MPC's weight_scaling, see Model and assumptions) was "
            "chosen by comparing noise-free runs with this table's values: the MPC rows here "
            "are therefore not an independent check of our MPC.",
            figures=(
                Figure(
                    "3d_per_case",
                    "fig8_mpc",
                    "Figure 8: MPC vs EnKF-TDE",
                    "Figure 8: 3D tracking, MPC vs EnKF-TDE",
                ),
            ),
        )
    )

    backends = [mpc_spec(plan, b) for b in MPC_BACKENDS]
    default = mpc_spec(plan)
    backends = [default] + [b for b in backends if b.key() != default.key()]
    specs8 = backends + [enkf_spec(plan, 100)]
    specs8 += _extras(plan, specs8)
    # timing needs few seeds: the alternative MPC backends (cvxpy is slow) run on TIMING_SEEDS
    t8 = tuple(
        Cell(
            {"controller": s.display, "case": c},
            plan.scenario(f"paper-case{c}-mpc"),
            s,
            seeds if s.key() == default.key() or s.name != "mpc" else seeds[:TIMING_SEEDS],
            paper_row("table8", s.name, c) if s.name in ("mpc", "enkf_tde") else None,
            traced=True,
            unavailable=mpc_reason if s.name == "mpc" else "",
        )
        for s in specs8
        for c in CASES
    )
    out.append(
        Experiment(
            "table8",
            "Mean per-step computation time, MPC (every QP backend) vs EnKF-TDE",
            "Table 8",
            "step_time",
            t8,
            note="Per decision step: the MPC decides every Ts = 0.2 s, the EnKF-TDE every "
            "T = 0.01 s. The paper's MPC value is compared with each of our backends; the "
            f"backends other than Table 7's run on the first {TIMING_SEEDS} seeds only.",
            figures=(
                Figure("bench_tables", "", "", "the benchmark's tables (make bench)"),
                Figure(
                    "step_time_distribution",
                    "table8_distribution",
                    "Per-step compute time distribution (timing pass)",
                    "Per-step compute time distribution (timing pass)",
                ),
            ),
        )
    )
    return out
