"""Report section renderers by study kind: `render(results, writer, study) -> [section, ...]`.

A section is a `workbench.report.blocks.Section` (id, title, typed blocks). Every study in a
manifest names its kind (`study["section"]`); a new kind of study adds its module here.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from workbench.report.blocks import Section
from workbench.report.sections import beyond_section, paper, study

Renderer = Callable[[Any, Any, dict[str, Any]], list[Section]]
RENDERERS: dict[str, Renderer] = {
    "paper": paper.render,
    "beyond": beyond_section.render,
    "study": study.render,
}


def renderer(kind: str) -> Renderer:
    if kind not in RENDERERS:
        raise KeyError(f"report section kind {kind!r}: unknown; known: {', '.join(RENDERERS)}")
    return RENDERERS[kind]
