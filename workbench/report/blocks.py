"""Building blocks of a report page: number formatting, markdown tables and the Writer that
writes tables/*.csv|md and figures/*.svg (atomically) as it collects the page's blocks.

A block is a typed dict with a `kind`, one of BLOCK_KINDS, built by the functions below (never
as a dict literal): the typed dicts say which keys each kind carries, and the template
(templates/index.html) has one branch per kind; a test keeps the two lists equal, and the
renderer refuses a block of an unknown kind or without a key its kind requires. A page is a
list of `Section`s.
"""

from __future__ import annotations

import functools
import math
import typing
from pathlib import Path
from typing import Any, Literal, NotRequired, TypedDict

import numpy as np
import pandas as pd

from workbench.report import figures
from workbench.study.results import atomic_write_text


class HeadingBlock(TypedDict):
    kind: Literal["heading"]
    text: str
    id: NotRequired[str]


class SubheadingBlock(TypedDict):
    kind: Literal["subheading"]
    text: str


class ParaBlock(TypedDict):
    kind: Literal["para"]
    text: str


class PreBlock(TypedDict):
    kind: Literal["pre"]
    text: str


class ListBlock(TypedDict):
    kind: Literal["list"]
    items: list[str]


class TableBlock(TypedDict):
    kind: Literal["table"]
    title: str
    columns: list[str]
    rows: list[list[str]]
    note: NotRequired[str]
    fold: NotRequired[bool]
    csv: NotRequired[str]
    md: NotRequired[str]


class FigureBlock(TypedDict):
    kind: Literal["figure"]
    src: str
    caption: str


class GlanceBlock(TypedDict):
    """The at-a-glance figure with its verdict sentences."""

    kind: Literal["glance"]
    src: str
    caption: str
    items: list[str]


Block = (
    HeadingBlock
    | SubheadingBlock
    | ParaBlock
    | PreBlock
    | ListBlock
    | TableBlock
    | FigureBlock
    | GlanceBlock
)
# kind -> its typed dict: the template's branches, and the keys check_blocks requires
BLOCK_TYPES: dict[str, type] = {
    "heading": HeadingBlock,
    "subheading": SubheadingBlock,
    "para": ParaBlock,
    "pre": PreBlock,
    "list": ListBlock,
    "table": TableBlock,
    "figure": FigureBlock,
    "glance": GlanceBlock,
}
BLOCK_KINDS = tuple(BLOCK_TYPES)


class Section(TypedDict):
    """One section of the page: its anchor, its title and its blocks, in order."""

    id: str
    title: str
    blocks: list[Block]


def check_blocks(blocks: list[Any]) -> None:
    """Every block has a kind the template draws (an unknown one would vanish silently) and the
    keys its typed dict requires (a missing one would stop the template half-way)."""
    for block in blocks:
        kind = block.get("kind") if isinstance(block, dict) else None
        if kind not in BLOCK_KINDS:
            raise ValueError(f"report block of unknown kind {kind!r}; known: {BLOCK_KINDS}")
        missing = sorted(required_keys(kind) - set(block))
        if missing:
            raise ValueError(f"report block of kind {kind!r} lacks {', '.join(missing)}")


@functools.cache
def required_keys(kind: str) -> frozenset[str]:
    """The keys a block of `kind` must carry (its typed dict's, NotRequired ones left out;
    read from the hints, as `__required_keys__` cannot see through postponed annotations)."""
    hints = typing.get_type_hints(BLOCK_TYPES[kind], include_extras=True)
    return frozenset(k for k, h in hints.items() if typing.get_origin(h) is not NotRequired)


def section(anchor: str, title: str, blocks: list[Block]) -> Section:
    return {"id": anchor, "title": title, "blocks": blocks}


def heading(text: str, anchor: str | None = None) -> HeadingBlock:
    block: HeadingBlock = {"kind": "heading", "text": text}
    if anchor is not None:
        block["id"] = anchor
    return block


def subheading(text: str) -> SubheadingBlock:
    return {"kind": "subheading", "text": text}


def bullet_list(items: list[str]) -> ListBlock:
    return {"kind": "list", "items": list(items)}


def plain_table(title: str, columns: list[str], rows: list[list[str]]) -> TableBlock:
    """A table shown on the page only (no tables/*.csv|md: Writer.table writes those)."""
    return {"kind": "table", "title": title, "columns": columns, "rows": rows}


def glance_figure(figure: FigureBlock, items: list[str]) -> GlanceBlock:
    """The at-a-glance figure (written by Writer.figure) with its verdict sentences."""
    return {"kind": "glance", "src": figure["src"], "caption": figure["caption"], "items": items}


CHECK = " ✓"  # marks a value that reproduces the paper's (see tables.agrees)
FOLD_ROWS = 8  # tables longer than this fold under <details> (summary first)

# --- formatting -----------------------------------------------------------------------------------


def fmt(x: Any, digits: int = 4) -> str:
    if x is None or (isinstance(x, float) and not math.isfinite(x)):
        return "-"
    if isinstance(x, (int, np.integer)) and not isinstance(x, bool):
        return str(int(x))
    if isinstance(x, (float, np.floating)):
        return f"{float(x):.{digits}g}"
    return str(x)


def ci(mean: float, lo: float, hi: float) -> str:
    if not np.isfinite(mean):
        return "-"
    if not (np.isfinite(lo) and np.isfinite(hi)):
        return fmt(mean)
    return f"{fmt(mean)} [{fmt(lo)}, {fmt(hi)}]"


def ratio(r: float, agree: Any) -> str:
    if not np.isfinite(r):
        return "-"
    return f"{r:.3g}" + (CHECK if agree is True else "")


def markdown(columns: list[str], rows: list[list[str]]) -> str:
    def esc(s: str) -> str:
        return str(s).replace("|", "\\|").replace("\n", " ")

    out = ["| " + " | ".join(esc(c) for c in columns) + " |"]
    out.append("|" + "|".join("---" for _ in columns) + "|")
    out += ["| " + " | ".join(esc(c) for c in row) + " |" for row in rows]
    return "\n".join(out) + "\n"


def frame_display(df: pd.DataFrame) -> tuple[list[str], list[list[str]]]:
    """Any DataFrame as strings (beyond tables, failures, verdicts)."""
    return [str(c) for c in df.columns], [[fmt(v) for v in row] for row in df.itertuples(False)]


# --- the writer -----------------------------------------------------------------------------------


class Writer:
    """Collects blocks for the HTML and writes tables/figures files as it goes."""

    def __init__(self, out: Path) -> None:
        self.out = out
        self.figures: list[str] = []
        self.tables: list[str] = []

    def table(
        self,
        name: str,
        title: str,
        cols,
        rows,
        numeric: pd.DataFrame | None,
        note="",
        fold: bool | None = None,
    ) -> TableBlock:
        md = markdown(cols, rows)
        atomic_write_text(self.out / "tables" / f"{name}.md", f"# {title}\n\n{md}")
        frame = numeric if numeric is not None else pd.DataFrame(rows, columns=cols)
        atomic_write_text(self.out / "tables" / f"{name}.csv", frame.to_csv(index=False))
        self.tables.append(name)
        return {
            "kind": "table",
            "title": title,
            "columns": cols,
            "rows": rows,
            "note": note,
            "fold": len(rows) > FOLD_ROWS if fold is None else fold,
            "csv": f"tables/{name}.csv",
            "md": f"tables/{name}.md",
        }

    def figure(self, name: str, fig: Any, caption: str) -> FigureBlock:
        figures.save_svg(fig, self.out / "figures" / f"{name}.svg")
        self.figures.append(name)
        return {"kind": "figure", "src": f"figures/{name}.svg", "caption": caption}


def para(text: str) -> ParaBlock:
    return {"kind": "para", "text": text}
