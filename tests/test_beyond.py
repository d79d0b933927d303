"""Beyond the paper: the classic EnKF's claims closed loop, uncertainty, currents, the grids and
the report's beyond section.

Closed-loop numbers asserted here were measured first (the comments give them) and are asserted
with a margin; every run is deterministic for its seed (common random numbers).
"""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest
from matplotlib.figure import Figure

from controllers.enkf_tde import EnKFTDEController, KFTDEController
from controllers.estimators import EnKFEstimator, KalmanEstimator
from controllers.linear import LinearController
from controllers.tdc import TDCController
from tests.helpers.paper_setup import CASE1, classic_tdc, context
from workbench.report import beyond_analysis, beyond_stats, beyond_text
from workbench.report.tables import Results
from workbench.sim.metrics import run_metrics
from workbench.sim.model import VehicleParams
from workbench.sim.noise import PAPER_CASES, NoiseCase
from workbench.sim.reference import StepReference
from workbench.sim.registry import ControllerSpec
from workbench.sim.runner import run
from workbench.sim.scenario import builtin_scenario
from workbench.study import beyond_grids
from workbench.study.experiment_manifest import cell_run_ids, experiment_to_dict
from workbench.study.experiments import Plan

SHORT = CASE1.with_(duration=60.0)  # 60-s runs, steady state t >= 20 s
LOW_Q = NoiseCase(q=tuple(beyond_grids.LOW_Q * q for q in CASE1.noise.q), r=CASE1.noise.r)


def steady_3d(trace) -> float:
    m = run_metrics(trace)
    return math.sqrt(sum(m[f"rms_steady_{a}"] ** 2 for a in "xyz"))


# --- the claims, closed loop ---------------------------------------------------------------------

SEEDS = range(6)


@pytest.fixture(scope="module")
def nominal_runs():
    """Case 1, exact parameters, 60 s: classic EnKF, EnKF-TDE and KF-TDE (TDC law), 6 seeds."""
    makers = {"classic": classic_tdc, "enkf": EnKFTDEController, "kf": KFTDEController}
    return {name: [run(SHORT, make(), s) for s in SEEDS] for name, make in makers.items()}


def test_classic_enkf_with_exact_parameters_is_at_least_as_good_as_enkf_tde(nominal_runs):
    rms = {name: np.mean([steady_3d(t) for t in runs]) for name, runs in nominal_runs.items()}
    # measured: classic 0.682, EnKF-TDE 0.776, KF-TDE 0.709 m (3-D, t >= 20 s, seeds 0-5)
    assert rms["classic"] <= rms["enkf"]
    assert rms["classic"] == pytest.approx(rms["kf"], rel=0.1)


def test_classic_enkf_error_grows_with_twice_the_drag(nominal_runs):
    """Paper Q: the classic EnKF's own position estimate acquires a bias (+6.9 cm sway,
    +14 cm heave after 60 s, the same on every seed), too small to move the RMS against the
    dead-reckoning drift; EnKF-TDE's estimate does not move. Q x 0.01 (a filter that trusts its
    model): the steady 3-D RMS grows x1.64 and the sway RMS x8.9 (seeds 0-3)."""
    drag2 = SHORT.with_(drag_scale=2.0)

    def bias(trace) -> np.ndarray:
        n = len(trace.eta_hat)
        return trace.eta_hat[-1] - trace.eta[n - 1]

    for seed in (0, 1):
        shift = bias(run(drag2, classic_tdc(), seed)) - bias(nominal_runs["classic"][seed])
        assert 0.06 <= shift[1] <= 0.08  # sway, measured 0.069
        assert 0.12 <= shift[2] <= 0.17  # heave, measured 0.144
        tde = bias(run(drag2, EnKFTDEController(), seed)) - bias(nominal_runs["enkf"][seed])
        assert np.all(np.abs(tde) < 0.01)

    trusting = SHORT.with_(noise=LOW_Q, noise_case=None)
    ratio3d, ratio_y, kf = [], [], []
    for s in range(4):
        a, b = (
            run(trusting, classic_tdc(), s),
            run(trusting.with_(drag_scale=2.0), classic_tdc(), s),
        )
        ratio3d.append((steady_3d(b), steady_3d(a)))
        ratio_y.append((run_metrics(b)["rms_steady_y"], run_metrics(a)["rms_steady_y"]))
        if s < 2:
            ka = run(trusting, KFTDEController(), s)
            kb = run(trusting.with_(drag_scale=2.0), KFTDEController(), s)
            kf.append(steady_3d(kb) / steady_3d(ka))
    grow = np.mean([x for x, _ in ratio3d]) / np.mean([y for _, y in ratio3d])
    grow_y = np.mean([x for x, _ in ratio_y]) / np.mean([y for _, y in ratio_y])
    assert grow >= 1.3  # measured 1.64
    assert grow_y >= 5.0  # measured 8.9
    assert all(abs(r - 1) < 0.05 for r in kf)  # the TDE forecast is unbiased: measured < 1%


def test_tde_absorbs_a_constant_current_and_the_linear_pd_does_not():
    """Noise-free, hold the origin in a 0.2 m/s current. TDC and EnKF-TDE end at a constant
    offset no larger than T |c| (forward-Euler dead reckoning of a vehicle that starts drifting
    with the water; 1.0 mm measured); the PD settles at -(k c + kq c^2) / Kp (its slow sway mode
    needs ~400 s)."""
    c = 0.2
    hold = builtin_scenario("noise-free").with_(
        reference=StepReference(target=(0.0, 0.0, 0.0)),
        duration=150.0,
        steady_start=100.0,
        current=(c, c, 0.0),
    )
    for make in (TDCController, EnKFTDEController, KFTDEController):
        tr = run(hold, make(), 0)
        err = (tr.eta_r - tr.eta)[tr.t >= 100.0]
        assert np.abs(err[:, :2]).max() <= hold.T * c + 1e-9
        assert np.ptp(err, axis=0).max() < 1e-9  # constant: no steady-state drift
    tr = run(hold.with_(duration=400.0), LinearController(), 0)
    err = (tr.eta_r - tr.eta)[tr.t >= 100.0]
    p = VehicleParams()
    expect = [-(p.k_u * c + p.k_uu * c * c) / 19.0, -(p.k_v * c + p.k_vv * c * c) / 8.0]
    np.testing.assert_allclose(err[-1, :2], expect, atol=hold.T * c + 1e-3)  # -0.651, -4.937 m
    assert np.abs(err[:, :2]).min() > 0.5


def kf_enkf_sampling_variance(q, r, n):
    """Per-step variance of v_hat(EnKF) - v_hat(KF) given the same forecast and measurement.

    d = (I - K) mean(q draws) + K mean(r draws) + dK (z - forecast), to first order, with
    dK = (I - K) dP (Q + R)^-1 from the sample covariance: K R / N + (1 - K)^2 Q (K + sum K) /
    (N - 1) per axis when z - forecast has variance Q + R, independent across axes.
    """
    k = q / (q + r)
    return k * r / n + (1 - k) ** 2 * q * (k + k.sum()) / (n - 1)


@pytest.mark.parametrize("case", [1, 2, 3])
def test_kf_and_enkf_estimates_agree_within_the_ensemble_sampling_error(case):
    q, r = PAPER_CASES[case].q_array, PAPER_CASES[case].r_array
    n, steps = 100, 20_000
    rng = np.random.default_rng(123)
    t = np.arange(steps) * 0.01
    v = np.stack([np.sin(t), np.cos(0.5 * t), 0.1 * t], axis=1)
    prediction = v + rng.standard_normal((steps, 3)) * np.sqrt(q)
    z = v + rng.standard_normal((steps, 3)) * np.sqrt(r)
    enkf, kf = EnKFEstimator(n_ensemble=n), KalmanEstimator()
    enkf.reset(context(q, r, seed=7))
    kf.reset(context(q, r, seed=8))
    d = np.array(
        [enkf.update(z[i], prediction[i]) - kf.update(z[i], prediction[i]) for i in range(steps)]
    )
    d = d[1:]
    theory = kf_enkf_sampling_variance(q, r, n)
    np.testing.assert_allclose(d.var(axis=0) / theory, 1.0, atol=0.1)  # measured within 2.5%
    assert np.all(np.abs(d.mean(axis=0)) < 4 * np.sqrt(theory / len(d)))


def test_kf_and_enkf_closed_loop_estimates_stay_within_a_few_sampling_stds(nominal_runs):
    """Closed loop the two estimates feed back through the law; on seeds 0-1 the per-step RMS
    difference is 1.2-2.5x the open-loop sampling std (x, y, z: 1.6, 1.2, 2.4)."""
    std = np.sqrt(kf_enkf_sampling_variance(CASE1.noise.q_array, CASE1.noise.r_array, 100))
    for a, b in zip(nominal_runs["enkf"][:2], nominal_runs["kf"][:2], strict=True):
        d = (a.v_hat - b.v_hat)[1:]
        ratio = np.sqrt((d**2).mean(axis=0)) / std
        assert np.all((ratio > 1.0) & (ratio < 3.5))
        assert np.all(np.abs(d.mean(axis=0)) < 0.05 * std)


def test_traced_velocity_is_the_measured_one_when_noise_free_in_a_current():
    sc = builtin_scenario("noise-free").with_(
        duration=2.0, steady_start=1.0, current=(0.2, 0.1, 0.0), current_tau=5.0, current_sigma=0.2
    )
    tr = run(sc, TDCController(), 0)
    np.testing.assert_allclose(tr.nu[:-1], tr.z, atol=1e-12)


# --- the experiment grid and the report section -----------------------------------------------


def test_experiment_grid():
    plan = Plan(seeds=(0, 1, 2))
    exps = {e.name: e for e in beyond_grids.experiments(plan)}
    assert set(exps) == {"beyond_uncertainty", "beyond_trusting", "beyond_disturbance"}
    assert all(e.part == "beyond" and e.kind == "rms" for e in exps.values())
    sweep = exps["beyond_uncertainty"]
    labels = {e.spec.display for e in beyond_grids.controllers(plan)}
    assert len(labels) == 7
    grid = {(c.labels["parameter"], c.labels["scale"], c.labels["controller"]) for c in sweep.cells}
    assert grid == {
        (p, s, c) for p in beyond_grids.PARAMETERS for s in beyond_grids.SCALES for c in labels
    }
    nominal = plan.scenario("paper-case1")
    for cell in sweep.cells:
        sc, field = cell.scenario, beyond_grids.PARAMETERS[cell.labels["parameter"]]
        assert getattr(sc, field) == cell.labels["scale"]
        others = set(beyond_grids.PARAMETERS.values()) - {field}
        assert all(getattr(sc, f) == 1.0 for f in others)
        assert sc.vehicle == nominal.vehicle and sc.noise == nominal.noise  # controllers' view
        if cell.labels["scale"] == 1.0:  # the same runs as the paper's tables
            assert sc.digest() == nominal.digest()
        assert cell.seeds == (0, 1, 2)
    for cell in exps["beyond_trusting"].cells:
        assert cell.scenario.noise.q == pytest.approx(tuple(0.01 * q for q in nominal.noise.q))
        assert cell.scenario.noise.r == nominal.noise.r
        assert cell.scenario.process_noise == "none"  # Q changes only the filters
    dist = exps["beyond_disturbance"].cells
    kinds = {c.labels["disturbance"] for c in dist}
    assert len(kinds) == 4
    for cell in dist:
        sc = cell.scenario
        d = cell.labels["disturbance"]
        assert (sc.current == beyond_grids.CURRENT) == d.startswith("current")
        assert (sc.current_sigma == beyond_grids.GM_SIGMA) == ("Gauss-Markov" in d)
        assert (sc.tau_max == beyond_grids.TAU_MAX) == d.startswith("saturation")
        assert len(cell.seeds) == (1 if cell.labels["noise"] == "noise-free" else 3)
    quick = beyond_grids.experiments(Plan(seeds=(0,), quick=True))[0]
    assert {c.labels["scale"] for c in quick.cells} == set(beyond_grids.QUICK_SCALES)
    off = beyond_grids.experiments(Plan(mpc_unavailable="no casadi"))[0]
    assert {c.unavailable for c in off.cells if c.spec.name == "mpc"} == {"no casadi"}
    mine = ControllerSpec("my_ctrl", {"gain": 2}, "Mine")
    extra = beyond_grids.experiments(Plan(seeds=(0,), extra=(mine, ControllerSpec("kf_tde"))))
    assert sum(c.spec == mine for c in extra[0].cells) == len(beyond_grids.PARAMETERS) * len(
        beyond_grids.SCALES
    )
    assert sum(c.spec.key() == "kf_tde[]" for c in extra[0].cells) == sum(
        c.spec.key() == "kf_tde[]" for c in sweep.cells
    )  # a drop-in equal to a built-in is not run twice


def synthetic_rows(classic_at_drag2: float) -> pd.DataFrame:
    """Sweep rows: RMS 1 for everyone, the classic EnKF's x `classic_at_drag2` at drag x2."""
    rows = []
    for p in beyond_grids.PARAMETERS:
        for s in (0.5, 1.0, 2.0):
            for c in (
                beyond_grids.TDC,
                beyond_grids.ENKF,
                beyond_grids.KF,
                beyond_grids.TDC_CLASSIC,
            ):
                for seed in range(4):
                    f = (
                        classic_at_drag2
                        if (c == beyond_grids.TDC_CLASSIC and p == "drag" and s == 2.0)
                        else 1.0
                    )
                    base = 1.0 + 0.01 * seed
                    rows.append(
                        {
                            "parameter": p,
                            "scale": s,
                            "controller": c,
                            "seed": seed,
                            "status": "ok",
                            "rms_steady_x": 0.0,
                            "rms_steady_y": base * f,
                            "rms_steady_z": 0.0,
                            "rms_whole_x": 0.0,
                            "rms_whole_y": base * f,
                            "rms_whole_z": 0.0,
                        }
                    )
    rows.append({**rows[-1], "seed": 9, "status": "failed", "rms_steady_y": 1e9})  # never averaged
    return beyond_stats.add_3d(pd.DataFrame(rows))


def test_analysis_is_computed_from_the_rows():
    rows = synthetic_rows(2.5)
    assert rows["rms_steady_3d"].iloc[0] == pytest.approx(1.0)
    r, lo, hi, n = beyond_stats.paired_ratio(
        rows,
        {"controller": beyond_grids.TDC_CLASSIC, "parameter": "drag", "scale": 2.0},
        {"controller": beyond_grids.TDC_CLASSIC, "parameter": "drag", "scale": 1.0},
    )
    assert (r, n) == (pytest.approx(2.5), 4) and lo == pytest.approx(2.5) == hi
    sens = beyond_stats.sensitivity(rows).set_index(["controller", "parameter"])
    assert sens.loc[(beyond_grids.TDC_CLASSIC, "drag"), "worst_ratio"] == pytest.approx(2.5)
    assert sens.loc[(beyond_grids.TDC_CLASSIC, "drag"), "at_scale"] == 2.0
    assert sens.loc[(beyond_grids.KF, "drag"), "worst_ratio"] == pytest.approx(1.0)
    table = beyond_stats.sweep_table(rows, "drag").set_index("controller")
    assert list(table.columns[:3]) == ["x0.5", "x1", "x2"]
    assert table.loc[beyond_grids.TDC_CLASSIC, "x2"] == pytest.approx(
        2.5 * 1.015
    )  # failed run excluded
    text = " ".join(beyond_text.uncertainty_sentences(rows))
    assert "x2.5 (drag x2)" in text and "degrades" in text and "+150%" in text
    calm = " ".join(beyond_text.uncertainty_sentences(synthetic_rows(1.02)))
    assert "not noticeably hurt" in calm and "+2%" in calm


def test_section_renders_from_results():
    plan = Plan(seeds=(0, 1))
    exps = beyond_grids.experiments(plan)
    rng = np.random.default_rng(0)
    runs = []
    for exp in exps:
        for cell in exp.cells:
            if cell.unavailable:
                continue
            for seed, rid in zip(cell.seeds, cell_run_ids(cell, "v"), strict=True):
                m = {
                    f"rms_{k}_{a}": float(rng.uniform(0.1, 1))
                    for k in ("whole", "steady")
                    for a in "xyz"
                }
                runs.append(
                    {
                        "run_id": rid,
                        "seed": seed,
                        "status": "ok",
                        "effort": 100.0,
                        "saturation": 0.5,
                        "duration": 100.0,
                        **m,
                    }
                )
    frame = pd.DataFrame(runs).drop_duplicates("run_id")
    res = Results({"experiments": [experiment_to_dict(e, "v") for e in exps]}, frame, None)
    sec = beyond_analysis.section(res)
    assert sec["title"] == "Beyond the paper"
    text = " ".join(sec["paragraphs"])
    assert "2 seeds" in text and "KF-TDE vs EnKF-TDE" in text and "saturation 150 N" in text
    assert {t["name"] for t in sec["tables"]} >= {"uncertainty_drag", "disturbance_case_1"}
    assert all(isinstance(t["frame"], pd.DataFrame) and len(t["frame"]) for t in sec["tables"])
    assert all(isinstance(f["figure"], Figure) for f in sec["figures"])
    empty = beyond_analysis.section(Results({"experiments": []}, pd.DataFrame(), None))
    assert empty["paragraphs"] and not empty["tables"]
