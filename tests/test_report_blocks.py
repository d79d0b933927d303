"""The report's blocks: the kinds the code builds are the kinds the template draws."""

from __future__ import annotations

import re
import typing
from pathlib import Path

import pytest

from workbench.report import blocks
from workbench.report.experiment_figures import DRAWERS
from workbench.study.catalog import compare_studies
from workbench.study.experiments import Plan

TEMPLATE = Path(blocks.__file__).resolve().parent / "templates" / "index.html"


def test_the_template_draws_exactly_the_declared_block_kinds() -> None:
    drawn = set(re.findall(r'b\.kind == "([a-z_]+)"', TEMPLATE.read_text()))
    assert drawn == set(blocks.BLOCK_KINDS)
    kinds = [typing.get_type_hints(t)["kind"] for t in typing.get_args(blocks.Block)]
    typed = {typing.get_args(k)[0] for k in kinds}
    assert typed == set(blocks.BLOCK_KINDS)


def test_a_block_of_an_unknown_kind_is_refused() -> None:
    blocks.check_blocks([blocks.para("fine"), blocks.heading("h", "a")])
    with pytest.raises(ValueError, match="unknown kind 'chart'"):
        blocks.check_blocks([{"kind": "chart"}])


def test_every_declared_figure_has_a_drawing() -> None:
    declared = {f.draw for s in compare_studies(Plan()) for e in s.experiments for f in e.figures}
    assert declared and declared <= set(DRAWERS)


def test_each_kind_maps_to_the_typed_dict_of_that_kind() -> None:
    for kind, typed in blocks.BLOCK_TYPES.items():
        assert typing.get_args(typing.get_type_hints(typed)["kind"]) == (kind,)
    assert set(blocks.BLOCK_TYPES.values()) == set(typing.get_args(blocks.Block))


def test_a_block_without_a_key_its_kind_requires_is_refused() -> None:
    table = blocks.plain_table("t", ["a"], [["1"]])
    blocks.check_blocks([table, blocks.subheading("s")])  # note, fold, csv, md not required
    with pytest.raises(ValueError, match="kind 'table' lacks columns"):
        blocks.check_blocks([{k: v for k, v in table.items() if k != "columns"}])
    with pytest.raises(ValueError, match="kind 'glance' lacks items"):
        blocks.check_blocks([{"kind": "glance", "src": "figures/g.svg", "caption": "c"}])


def test_renderers_build_blocks_with_the_constructors_not_dict_literals() -> None:
    """A block or section typed out as a dict literal escapes the typed dicts: only blocks.py
    writes them."""
    report = Path(blocks.__file__).resolve().parent
    literal = re.compile(r"\"(kind|blocks)\"\s*:|\b(dict|update)\(\s*kind\s*=")
    found = [
        f"{path.relative_to(report)}:{n}"
        for path in sorted(report.rglob("*.py"))
        if path.name != "blocks.py"
        for n, line in enumerate(path.read_text().splitlines(), 1)
        if literal.search(line)
    ]
    assert found == []
