"""A fit of the paper's readings (renderer kind "fit"): the outcome per table, then each
table's space, the per-value ratios of the confirmed combinations and the grid's closest."""

from __future__ import annotations

from typing import Any

from workbench.report import fit_blocks
from workbench.report.blocks import Section, Writer, section
from workbench.report.tables import Results


def render(res: Results, w: Writer, study: dict[str, Any]) -> list[Section]:
    meta = study.get("meta", {})
    blocks = fit_blocks.outcome_blocks(res, meta, w, "fit_")
    blocks += fit_blocks.table_blocks(res, meta, w, "fit_")
    return [section("fit", "Which readings of the paper come closest to its tables", blocks)]
