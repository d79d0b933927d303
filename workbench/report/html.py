"""`python -m workbench report`: render a report from its data/ (no simulation), and the
renderer that `compare` and `study` call.

Outputs: index.html (Jinja2, autoescape on: every controller name, option and error message is
escaped), figures/*.svg (byte-identical on rerun), tables/*.csv (numbers) and tables/*.md (the
same table as shown). Each file is written atomically.

A report shows the studies of its manifest, each by the section renderer its `section` kind
names (`workbench.report.sections.RENDERERS`), then the sections every report has: failures,
model and assumptions, provenance. A new kind of study registers a renderer there; this module
does not change. Manifests written before studies existed render as the paper + beyond study.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pandas as pd
from jinja2 import Environment, FileSystemLoader, StrictUndefined

from workbench.report import limits, tables, timing
from workbench.report.blocks import (
    Block,
    Section,
    Writer,
    bullet_list,
    check_blocks,
    fmt,
    frame_display,
    para,
    section,
)
from workbench.report.sections import renderer as section_renderer
from workbench.study.catalog import PAPER_TITLE
from workbench.study.results import atomic_write_text

TEMPLATES = Path(__file__).resolve().parent / "templates"


def failure_blocks(res: tables.Results, w: Writer) -> list[Block]:
    fails = tables.failures(res)
    blocks: list[Block] = []
    unav = tables.unavailable_cells(res)
    if unav:
        blocks.append(bullet_list([f"{e}: {lbl} unavailable: {why}" for e, lbl, why in unav]))
    if fails.empty:
        blocks.append(para("Every run finished ok."))
        return blocks
    counts = fails.groupby(["controller", "status"]).size().reset_index(name="runs")
    blocks.append(para(f"{len(fails)} runs did not finish ok; they are excluded from every mean."))
    cols, rows = frame_display(counts)
    blocks.append(w.table("failure_counts", "Failures by controller", cols, rows, counts))
    cols, rows = frame_display(fails)
    blocks.append(w.table("failures", "Every failed or diverged run", cols, rows, fails))
    return blocks


def metadata_blocks(res: tables.Results, w: Writer) -> list[Block]:
    m = res.manifest
    p, s = m.get("provenance", {}), m.get("settings", {})
    dirty = {True: "yes (uncommitted changes)", False: "no", None: "unknown"}[p.get("dirty")]
    items = [
        f"git commit: {p.get('commit')}; dirty: {dirty}",
        "code version (hash of the simulation code, part of every run id): "
        f"{s.get('code_version')}",
        f"Python {p.get('python')} ({p.get('implementation')}), {p.get('platform')}",
        f"CPU: {p.get('cpu')}, {p.get('cores')} cores; load average (1, 5, 15 min) when the "
        f"runs finished: {p.get('load_average')}",
        "packages: " + ", ".join(f"{k} {v}" for k, v in p.get("packages", {}).items()),
        f"date: {p.get('date')}",
        f"seeds: {_seed_text(s)} ({s.get('seeds')} per cell); quick: {s.get('quick')}",
        f"runs: {s.get('runs')} unique ({s.get('reused')} reused from the cache); executor "
        f"{s.get('executor')}, jobs {s.get('jobs')} (accuracy runs only: their own step times "
        "are contended and never shown as compute times)",
        f"wall time of the accuracy runs: {fmt(s.get('wall_s'), 4)} s",
        timing.method_text(res),
        f"per-step time budget: {s.get('step_budget_ms') or 'none'} ms",
    ]
    if s.get("only"):
        items.append(f"experiments restricted with --only {s['only']}")
    blocks: list[Block] = [bullet_list(items)]
    rows = limits.limit_rows(m.get("actuator_limits", []))
    if rows:
        title = "Actuator limits per controller and scenario"
        blocks.append(w.table("actuator_limits", title, limits.LIMIT_COLUMNS, rows, None))
    sc = pd.DataFrame(m.get("scenarios", []))
    if not sc.empty:
        cols, rows = frame_display(sc)
        blocks.append(
            w.table("scenarios", "Scenarios (digest = hash of every field)", cols, rows, sc)
        )
    ctrl = m.get("controllers", [])
    if ctrl:
        rows = [
            [
                c["label"],
                c["name"],
                c["source"],
                ", ".join(f"{k}={v}" for k, v in sorted(c["options_in_force"].items())),
                c.get("unavailable", ""),
            ]
            for c in ctrl
        ]
        cols = ["label", "controller", "source", "options in force", "unavailable"]
        blocks.append(w.table("controllers", "Controllers and options in force", cols, rows, None))
    return blocks


def _seed_text(settings: dict[str, Any]) -> str:
    seeds = settings.get("seed_list")
    if seeds and seeds != list(range(len(seeds))):
        return ", ".join(map(str, seeds))
    return f"0..{int(settings.get('seeds', 1)) - 1}"


def assumption_blocks(res: tables.Results, w: Writer) -> list[Block]:
    rows = [
        [a["topic"], a["choice"], a["alternatives"]] for a in res.manifest.get("assumptions", [])
    ]
    cols = ["topic", "choice in force", "alternatives shown"]
    return [w.table("assumptions", "Model and assumptions", cols, rows, None)]


PAPER_LIMITS = (
    "The paper's setting, kept by the compare: its TDC, linear and EnKF-TDE laws have no "
    "actuator limit (the paper states none; scenario tau_max = inf), its MPC holds its own "
    "±300 N (Table 6). The limits in force are in the Provenance section's table."
)


def limit_warning_section(res: tables.Results, paper: bool) -> Section | None:
    """The top-of-page warning when the controllers ran with different actuator limits."""
    warnings = limits.actuator_limit_warning(res.manifest.get("actuator_limits", []))
    if not warnings:
        return None
    blocks = [para(f"Warning: {text}") for text in warnings]
    if paper:
        blocks.append(para(PAPER_LIMITS))
    return section("limits_warning", "Warning: different actuator limits", blocks)


def studies_of(manifest: dict[str, Any]) -> list[dict[str, Any]]:
    """The manifest's studies; an older manifest (no studies) is the paper + beyond study."""
    studies = manifest.get("studies")
    if studies is not None:
        return list(studies)
    return [
        {"name": "paper", "title": PAPER_TITLE, "section": "paper"},
        {"name": "beyond", "title": "Beyond the paper", "section": "beyond"},
    ]


def render_report(out_dir: str | Path) -> Path:
    """Every table, figure and index.html from out_dir/data. Returns the index path."""
    out = Path(out_dir)
    res = tables.Results.load(out)
    w = Writer(out)
    studies = studies_of(res.manifest)
    sections: list[Section] = []
    paper = any(s["section"] == "paper" for s in studies)
    warning = limit_warning_section(res, paper)
    if warning is not None:
        sections.append(warning)
    for study in studies:
        sections += section_renderer(study["section"])(res, w, study)
    sections.append(section("failures", "Failures", failure_blocks(res, w)))
    if res.manifest.get("assumptions"):
        sections.append(section("assumptions", "Model and assumptions", assumption_blocks(res, w)))
    sections.append(section("metadata", "Provenance", metadata_blocks(res, w)))
    for sec in sections:
        check_blocks(sec["blocks"])

    env = Environment(
        loader=FileSystemLoader(TEMPLATES), autoescape=True, undefined=StrictUndefined
    )
    html = env.get_template("index.html").render(
        title=studies[0]["title"] if studies else PAPER_TITLE,
        paper=paper,
        intro=next((s.get("description", "") for s in studies if s.get("description")), ""),
        sections=sections,
        settings=res.manifest.get("settings", {}),
        provenance=res.manifest.get("provenance", {}),
    )
    path = out / "index.html"
    atomic_write_text(path, html)
    _remove_stale(out, w)
    return path


def _remove_stale(out: Path, w: Writer) -> None:
    """Drop figures and tables an earlier render wrote that this one does not reference."""
    for path in (out / "figures").glob("*.svg"):
        if path.stem not in w.figures:
            path.unlink(missing_ok=True)
    for path in [*(out / "tables").glob("*.csv"), *(out / "tables").glob("*.md")]:
        if path.stem not in w.tables:
            path.unlink(missing_ok=True)
