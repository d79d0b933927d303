"""The beyond-the-paper study's report section (renderer kind "beyond"): the generic tables
of its experiments, then the analysis of `workbench.report.beyond_analysis` (numbers computed,
never typed in)."""

from __future__ import annotations

from typing import Any

from workbench.report import beyond_analysis, tables
from workbench.report.blocks import Block, Section, Writer, frame_display, heading, para, section
from workbench.report.experiment_display import experiment_blocks


def beyond_blocks(res: tables.Results, w: Writer, study: dict[str, Any]) -> tuple[str, list[Block]]:
    title = "Beyond the paper"
    blocks: list[Block] = []
    for exp in res.study_experiments(study, "beyond"):
        blocks.append(heading(exp["title"], exp["name"]))
        blocks += experiment_blocks(res, exp, w)
    sec = beyond_analysis.section(res)
    title = str(sec.get("title", title))
    blocks += [para(str(p)) for p in sec.get("paragraphs", [])]
    for t in sec.get("tables", []):
        cols, rows = frame_display(t["frame"])
        blocks.append(
            w.table(f"beyond_{t['name']}", t["title"], cols, rows, t["frame"], t.get("note", ""))
        )
    for f in sec.get("figures", []):
        blocks.append(w.figure(f"beyond_{f['name']}", f["figure"], f["title"]))
    return title, blocks


def render(res: tables.Results, w: Writer, study: dict[str, Any]) -> list[Section]:
    if not res.study_experiments(study, "beyond"):
        return []
    title, blocks = beyond_blocks(res, w, study)
    return [section("beyond", title, blocks)]
