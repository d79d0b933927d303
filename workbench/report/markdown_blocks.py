"""The benchmark's Markdown (`bench.md`, written by `make bench`) as report blocks: headings,
paragraphs and HTML tables instead of a preformatted block. Only the subset bench.md uses:
`#`/`##` headings, pipe tables with a `|---|` rule, and paragraphs."""

from __future__ import annotations

import re

from workbench.report.blocks import Block, plain_table, subheading
from workbench.report.blocks import para as paragraph

_RULE = re.compile(r"^\|?\s*:?-{3,}:?\s*(\|\s*:?-{3,}:?\s*)*\|?\s*$")


def _cells(line: str) -> list[str]:
    body = line.strip()
    body = body[1:] if body.startswith("|") else body
    body = body[:-1] if body.endswith("|") else body
    return [c.strip().replace("\\|", "|") for c in re.split(r"(?<!\\)\|", body)]


def markdown_blocks(text: str, skip_title: bool = True) -> list[Block]:
    """Blocks for the report template: subheadings, paragraphs and tables."""
    blocks: list[Block] = []
    para: list[str] = []
    lines = text.splitlines()

    def flush() -> None:
        if para:
            blocks.append(paragraph(" ".join(para)))
            para.clear()

    i = 0
    while i < len(lines):
        line = lines[i].rstrip()
        if not line.strip():
            flush()
        elif line.startswith("#"):
            flush()
            level = len(line) - len(line.lstrip("#"))
            if not (skip_title and level == 1):
                blocks.append(subheading(line.lstrip("#").strip()))
        elif line.lstrip().startswith("|") and i + 1 < len(lines) and _RULE.match(lines[i + 1]):
            flush()
            columns = _cells(line)
            rows = []
            i += 2
            while i < len(lines) and lines[i].lstrip().startswith("|"):
                rows.append(_cells(lines[i]))
                i += 1
            blocks.append(plain_table("", columns, rows))
            continue
        else:
            para.append(line.strip())
        i += 1
    flush()
    return blocks
