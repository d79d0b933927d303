"""Figures sized to their content, checked without a browser: every text matplotlib draws lies
inside the figure's canvas (the renderer's own text boxes) for any number of scenarios,
controllers and sweep points and for long labels; swept tuples read as what they mean."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from matplotlib.figure import Figure

from workbench.cli.main import main
from workbench.report import figures, sweep_text
from workbench.report.figure_fit import clipped_texts, drawn_texts, fit_to_content
from workbench.report.study_figures import fig_sweep

LONG = "EnKF-TDE with a long descriptive label that no legend column holds (N = 100 members)"


def trace(seed: int, status: str = "ok") -> dict:
    rng = np.random.default_rng(seed)
    t = np.linspace(0.0, 10.0, 101)
    ref = np.column_stack([np.sin(t), np.cos(t), 0.1 * t])
    eta = ref + rng.normal(0.0, 0.05, ref.shape) * (1 + seed)
    tr = {"t": t, "eta": eta, "eta_r": ref, "status": status}
    if status != "ok":
        tr["fail_time"] = 6.5
    return tr


def panels(n_scen: int, n_ctrl: int) -> list:
    labels = [f"controller {k}" for k in range(n_ctrl - 1)] + [LONG]
    return [
        (
            f"scenario {j}: a helix under a cross-current of a rather long description",
            [(c, trace(j * 10 + k, "diverged" if k == 1 else "ok")) for k, c in enumerate(labels)],
        )
        for j in range(n_scen)
    ]


TITLE = "Trajectories, seed 0 at current y = 0.25 m/s, drag_scale = 1.5 (a long figure title)"


def test_the_check_sees_a_clipped_title_and_the_fit_removes_it() -> None:
    fig = Figure(figsize=(2.0, 2.0))
    ax = fig.add_subplot(1, 1, 1)
    ax.plot([0, 1], [0, 1000])
    ax.set_ylabel("a long axis label (units)")
    fig.suptitle(TITLE)
    clipped = clipped_texts(fig)
    assert any("Trajectories" in c for c in clipped), clipped
    fit_to_content(fig)
    assert clipped_texts(fig) == []
    assert fig.get_size_inches()[0] > 2.0  # grown to the title, not shrunk to the axes


def test_the_fit_trims_blank_margins() -> None:
    fig = Figure(figsize=(12.0, 9.0))
    fig.add_axes([0.4, 0.4, 0.2, 0.2]).plot([0, 1], [0, 1])
    fit_to_content(fig)
    w, h = fig.get_size_inches()
    assert w < 4.0 and h < 3.0 and clipped_texts(fig) == []


@pytest.mark.parametrize(("n_scen", "n_ctrl"), [(1, 1), (1, 6), (4, 12)])
def test_trajectory_and_error_figures_hold_every_text(n_scen: int, n_ctrl: int) -> None:
    data = panels(n_scen, n_ctrl)
    for fig in (figures.fig_3d_panels(data, TITLE), figures.fig_errors(data, TITLE)):
        assert clipped_texts(fig) == []
        texts = [t.get_text() for t, _ in drawn_texts(fig)]
        assert any(t.startswith("scenario 0") for t in texts)  # panel titles drawn, wrapped
        assert any(t.startswith("EnKF-TDE with a long") for t in texts)  # one legend entry
        assert fig.get_size_inches()[0] < 14.0  # at most three panels per row


def test_step_time_figure_holds_every_text() -> None:
    lines = [(f"controller {k}" if k else LONG, list(np.geomspace(5, 500, 101))) for k in range(9)]
    fig = figures.fig_step_time(lines, TITLE + ", and the scenario's label")
    assert clipped_texts(fig) == []


def test_error_panels_are_named_x_y_z() -> None:
    fig = figures.fig_errors(panels(1, 2), TITLE)
    texts = {t.get_text() for t, _ in drawn_texts(fig)}
    assert {"x error (m)", "y error (m)", "z error (m)", "x", "y", "z"} <= texts


def test_one_colour_per_controller_in_every_panel() -> None:
    """A panel without a controller's run keeps the others' colours (no shift of the cycle)."""
    data = panels(2, 2)
    data[1] = (data[1][0], [(data[1][1][0][0], None), *data[1][1][1:]])
    fig = figures.fig_errors(data, TITLE)
    per_panel = [
        {line.get_label(): line.get_color() for line in ax.get_lines()} for ax in fig.axes[:6:3]
    ]
    first, second = per_panel
    for label, colour in second.items():
        assert first.get(label) == colour, label


def sweep_table(field: str, values: list, n_ctrl: int, n_scen: int = 1) -> pd.DataFrame:
    rows = []
    for j in range(n_scen):
        for v in values:
            for k in range(n_ctrl):
                shown = ", ".join(map(str, v)) if isinstance(v, list) else v
                row = {"scenario": f"scenario {j}", field: shown,
                       "controller": LONG if k == 0 else f"controller {k}",
                       "scenario_digest": "d", "spec_key": "k"}  # fmt: skip
                for a in "xyz":
                    m = 0.1 + 0.01 * k
                    row.update({f"rms_steady_{a}_mean": m, f"rms_steady_{a}_lo": m * 0.9,
                                f"rms_steady_{a}_hi": m * 1.1})  # fmt: skip
                rows.append(row)
    return pd.DataFrame(rows)


@pytest.mark.parametrize(
    ("field", "values", "n_ctrl", "n_scen"),
    [
        ("current", [[0.0, 0.0, 0.0], [0.0, 0.25, 0.0], [0.0, 0.5, 0.0]], 5, 1),
        ("current", [[0.1, 0.0, 0.0], [0.0, 0.25, 0.0]], 2, 3),
        ("T", [0.01, 0.02, 0.05], 1, 1),
        ("drag_scale", [round(0.1 * k, 1) for k in range(1, 31)], 9, 2),
        ("controller.EnKF.n_ensemble", list(range(10, 200, 10)), 3, 1),
    ],
)
def test_sweep_figures_hold_every_text(field, values, n_ctrl, n_scen) -> None:
    cols = [f"rms_steady_{a}" for a in "xyz"]
    fig = fig_sweep(sweep_table(field, values, n_ctrl, n_scen), field, values, cols, TITLE)
    assert clipped_texts(fig) == []
    texts = [t.get_text() for t, _ in drawn_texts(fig)]
    assert not any(t.count(",") >= 2 and t.startswith("0") for t in texts)  # no bare tuples
    legend = [t for ax in fig.axes for leg in [ax.get_legend()] if leg for t in leg.get_texts()]
    assert legend and min(t.get_fontsize() for t in legend) >= 7  # readable


def test_tuple_sweeps_read_as_component_and_unit() -> None:
    values = [[0.0, 0.0, 0.0], [0.0, 0.25, 0.0]]
    assert sweep_text.axis_label("current", values) == "current y (m/s)"
    assert sweep_text.point_text("current", values, values[1]) == "current y = 0.25 m/s"
    assert sweep_text.tick_text("current", values, values[1]) == "0.25"
    both = [[0.1, 0.0, 0.0], [0.0, 0.25, 0.0]]
    assert sweep_text.tick_text("current", both, both[1]) == "x 0, y 0.25"
    assert sweep_text.point_text("T", [0.01, 0.02], 0.02) == "T = 0.02 s"
    assert sweep_text.point_text("reference.radius", [1.0, 3.0], 3.0) == "reference.radius = 3 m"
    assert sweep_text.axis_label("controller.TDC.gain", [1, 2]) == "controller.TDC.gain"


STUDY = f"""
title = "A one-scenario study under a swept cross-current, with labels longer than a panel"
seeds = 2
baseline = "TDC"
metrics = ["rms_whole", "rms_steady", "effort"]
[[scenario]]
label = "waypoints under a cross-current, a scenario label longer than its panel is wide"
base = "paper-case1"
duration = 1.0
steady_start = 0.5
[[controller]]
label = "TDC"
name = "tdc"
[[controller]]
label = "{LONG}"
name = "kf_tde"
[[sweep]]
field = "current"
values = [[0.0, 0.0, 0.0], [0.0, 0.25, 0.0]]
"""


def test_every_figure_of_a_study_report_holds_its_text(tmp_path: Path, monkeypatch) -> None:
    """The figures as the study section draws them (intercepted on their way to SVG)."""
    path = tmp_path / "s.toml"
    path.write_text(STUDY)
    drawn: dict[str, Figure] = {}
    save = figures.save_svg

    def keep(fig: Figure, out: Path) -> None:
        drawn[out.stem] = fig
        save(fig, out)

    monkeypatch.setattr(figures, "save_svg", keep)
    assert (
        main(["study", str(path), "--jobs", "1", "--no-timing", "--out", str(tmp_path / "out")])
        == 0
    )
    assert {"study_sweep_1", "study_trajectories", "study_errors"} <= set(drawn)
    for name, fig in drawn.items():
        assert clipped_texts(fig) == [], name
    sweep = [t.get_text() for t, _ in drawn_texts(drawn["study_sweep_1"])]
    assert "current y (m/s)" in sweep and "0.25" in sweep
    title = " ".join(t.get_text() for t, _ in drawn_texts(drawn["study_trajectories"]))
    assert "current y = 0 m/s" in title.replace("\n", " ")


def test_figures_without_runs_still_draw() -> None:
    """A panel whose runs all failed to store a trace, or no panel at all, draws (a title)."""
    for fig in (
        figures.fig_3d_panels([], TITLE),
        figures.fig_errors([("case", [("TDC", None)])], TITLE),
        figures.fig_step_time([("TDC", [])], TITLE),
    ):
        assert clipped_texts(fig) == []
        assert any(t.get_text().startswith("Trajectories") for t, _ in drawn_texts(fig))


def test_sweep_axis_goes_log_for_wide_positive_intervals() -> None:
    values = [0.01, 0.02]
    cols = [f"rms_steady_{a}" for a in "xyz"]
    narrow = sweep_table("T", values, 2)
    wide = narrow.copy()
    wide["rms_steady_x_lo"] = wide["rms_steady_x_mean"] / 100
    scales = [
        [ax.get_yscale() for ax in fig_sweep(t, "T", values, cols, TITLE).axes[:3]]
        for t in (narrow, wide)
    ]
    assert scales == [["linear"] * 3, ["log", "linear", "linear"]]


def test_the_compute_time_figure_compares_per_decision_and_per_simulated_second() -> None:
    lines = [("MPC", [10.0, 20.0, 40.0, 80.0]), (LONG, [5.0, 6.0, 7.0, 9.0])]
    rates = [("MPC", 0.4, 0.3, 0.5), (LONG, 0.7, 0.6, 0.8)]  # the MPC cheaper per second
    fig = figures.fig_step_time(lines, TITLE, rates)
    decision, second = fig.axes[:2]
    assert "per decision step" in decision.get_xlabel()
    assert "per simulated second" in second.get_xlabel()
    dots = [ln for ln in second.get_lines() if ln.get_marker() == "o"]
    assert [float(d.get_xdata()[0]) for d in dots] == [0.4, 0.7]
    whiskers = [ln for ln in second.get_lines() if ln.get_marker() != "o"]
    assert [list(map(float, ln.get_xdata())) for ln in whiskers] == [[0.3, 0.5], [0.6, 0.8]]
    assert clipped_texts(fig) == []
    # an older timing document (no per-seed entries): the distribution alone, as before
    nan = float("nan")
    alone = figures.fig_step_time(lines, TITLE, [("MPC", nan, nan, nan)])
    assert len([a for a in alone.axes if a.get_xlabel()]) == 1
