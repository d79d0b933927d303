"""`plot` writes a valid SVG and PNG for a trace of every built-in controller, every text of
its figure inside the canvas."""

from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

from workbench.cli.main import main
from workbench.report.figure_fit import clipped_texts
from workbench.report.trace_plot import trace_figure
from workbench.sim.registry import BUILTINS
from workbench.sim.trace import Trace


@pytest.mark.parametrize("name", list(BUILTINS))
def test_plot_svg_and_png(name: str, tmp_path: Path, capsys) -> None:
    toml = tmp_path / "short.toml"
    toml.write_text('base = "paper-case1"\nduration = 4.0\nsteady_start = 2.0\n')
    trace = tmp_path / f"{name}.npz"
    assert main(["run", "--scenario", str(toml), "--controller", name, "--out", str(trace)]) == 0
    svg, png = tmp_path / "a.svg", tmp_path / "a.png"
    assert main(["plot", str(trace), "-o", str(svg)]) == 0
    assert main(["plot", str(trace), "-o", str(png)]) == 0
    root = ET.parse(svg).getroot()
    assert root.tag.endswith("svg")
    text = svg.read_text()
    assert "path (earth frame)" in text and "position error" in text and name in text
    data = png.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 20_000
    width, height = int.from_bytes(data[16:20], "big"), int.from_bytes(data[20:24], "big")
    assert 1000 < width < 1400 and 750 < height < 1050  # 11 x 8 in at 110 dpi, fitted
    assert clipped_texts(trace_figure(Trace.load(trace))) == []


def test_plot_bad_input_is_one_line(tmp_path: Path, capsys) -> None:
    (tmp_path / "x.npz").write_text("not a trace")
    for argv in (
        ["plot", str(tmp_path / "x.npz"), "-o", str(tmp_path / "a.pdf")],
        ["plot", str(tmp_path / "x.npz"), "-o", str(tmp_path / "a.svg")],
        ["plot", str(tmp_path / "missing.npz"), "-o", str(tmp_path / "a.svg")],
    ):
        assert main(argv) == 2
        assert len(capsys.readouterr().err.strip().splitlines()) == 1


def test_an_empty_npz_is_one_line_saying_it_is_no_trace(tmp_path: Path, capsys) -> None:
    import numpy as np

    np.savez(tmp_path / "empty.npz")
    assert main(["plot", str(tmp_path / "empty.npz"), "-o", str(tmp_path / "a.svg")]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "not a trace saved by `run --out`" in err, err
    assert not (tmp_path / "a.svg").exists()
