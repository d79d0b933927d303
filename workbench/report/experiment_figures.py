"""The figures experiments declare, drawn by name.

An experiment lists its figures (`workbench.study.experiments.Figure`: which drawing, the file,
the title, the caption); `declared_figures` draws each with the function registered here under
its `draw` name. A new figure is its declaration plus, for a new kind of drawing, one function
decorated with `@drawer("name")` in this module: no renderer switches on experiment names.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from workbench.report import figures, tables, timing
from workbench.report.blocks import Block, Writer, para
from workbench.report.markdown_blocks import markdown_blocks

Drawer = Callable[[tables.Results, dict[str, Any], dict[str, str], Writer], list[Block]]
DRAWERS: dict[str, Drawer] = {}


def drawer(name: str) -> Callable[[Drawer], Drawer]:
    """Register a drawing function under `name` (what an experiment's Figure.draw says)."""

    def register(fn: Drawer) -> Drawer:
        DRAWERS[name] = fn
        return fn

    return register


def declared_figures(res: tables.Results, exp: dict[str, Any], w: Writer) -> list[Block]:
    """Every figure the experiment declares, in its order (none for a manifest written before
    figures were declared)."""
    blocks: list[Block] = []
    for fig in exp.get("figures", []):
        draw = DRAWERS.get(fig["draw"])
        if draw is None:
            blocks.append(para(f"(figure {fig['file']!r}: no drawing named {fig['draw']!r})"))
            continue
        blocks += draw(res, exp, fig, w)
    return blocks


def _cases(exp: dict[str, Any]) -> list[Any]:
    return sorted({c["labels"]["case"] for c in exp["cells"] if "case" in c["labels"]})


def _seed0(exp: dict[str, Any]) -> str:
    return f"seed {exp['cells'][0]['seeds'][0]}" if exp["cells"] else ""


def _traced(res: tables.Results, exp: dict[str, Any], **labels: Any) -> list[tuple[str, Any]]:
    out = []
    for cell in exp["cells"]:
        if all(cell["labels"].get(k) == v for k, v in labels.items()):
            out.append((cell["label"], res.trace(cell)))
    return out


@drawer("tracking_per_cell")
def tracking_per_cell(res, exp, fig, w) -> list[Block]:
    """One tracking figure per cell (a noise case each), seed 0."""
    out = []
    for cell in exp["cells"]:
        c = cell["labels"]["case"]
        drawn = figures.fig_tracking(
            res.trace(cell), f"{fig['title']}: noise case {c}, {_seed0(exp)}"
        )
        out.append(w.figure(f"{fig['file']}_case{c}", drawn, f"{fig['caption']}, case {c}"))
    return out


@drawer("3d_per_sampling_time")
def panels_3d_per_sampling_time(res, exp, fig, w) -> list[Block]:
    """A 3-D panel per sampling time T."""
    panels = [(f"T = {c['labels']['T']} s", [("EnKF-TDE", res.trace(c))]) for c in exp["cells"]]
    drawn = figures.fig_3d_panels(panels, f"{fig['title']}, {_seed0(exp)}")
    return [w.figure(fig["file"], drawn, fig["caption"])]


@drawer("3d_per_case")
def panels_3d_per_case(res, exp, fig, w) -> list[Block]:
    """A 3-D panel per noise case, every traced controller in it."""
    panels = [(f"case {c}", _traced(res, exp, case=c)) for c in _cases(exp)]
    drawn = figures.fig_3d_panels(panels, f"{fig['title']}, {_seed0(exp)}")
    return [w.figure(fig["file"], drawn, fig["caption"])]


@drawer("errors_per_case")
def errors_per_case(res, exp, fig, w) -> list[Block]:
    """Tracking error against time, a column per noise case."""
    cols = [(f"case {c}", _traced(res, exp, case=c)) for c in _cases(exp)]
    drawn = figures.fig_errors(cols, f"{fig['title']}, {_seed0(exp)}")
    return [w.figure(fig["file"], drawn, fig["caption"])]


@drawer("bench_tables")
def bench_tables(res, exp, fig, w) -> list[Block]:
    """The benchmark's own tables (bench.md), when `make bench` wrote them beside the report."""
    if not (w.out / "bench.md").is_file():
        return []
    intro = para(
        "The benchmark (`make bench`, every controller in one process, see bench.json; "
        "run separately, possibly on other code) measured:"
    )
    return [intro, *markdown_blocks((w.out / "bench.md").read_text())]


@drawer("step_time_distribution")
def step_time_distribution(res, exp, fig, w) -> list[Block]:
    """The timing pass's per-step compute-time distribution on the first noise case."""
    cases = _cases(exp)
    if not cases:
        return []
    lines = timing.step_time_lines(res, exp, cases[0])
    if not any(len(p) for _, p in lines):
        return []
    title = f"{fig['title']}, case {cases[0]}"
    cells = [c for c in exp["cells"] if c["labels"].get("case") == cases[0]]
    drawn = figures.fig_step_time(lines, title, timing.per_second_rates(res, cells))
    return [w.figure(fig["file"], drawn, title)]
