"""The README, the docs and the code's docstrings and comments quote no measured number (a
timing, a speed-up, a run time, an approximate error): those change with every machine and
pass, so the prose points to the report files that `make compare` and `make bench` write
(reports/index.html, reports/tables/*.md, reports/bench.md) instead.

Parameters (T = 0.01 s, a 600 s deadline), limits and targets (<= 8 us, at least 1 us), the
paper's own numbers in quotes, and commands or TOML in code are not measurements and are left
alone."""

from __future__ import annotations

import ast
import io
import re
import tokenize
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
# docs/reference.md is generated from the code and holds no measurement
PAGES = [ROOT / "README.md", ROOT / "CONTRIBUTING.md"] + sorted(
    p for p in (ROOT / "docs").glob("*.md") if p.name != "reference.md"
)
CODE = sorted(p for d in ("controllers", "workbench", "examples") for p in (ROOT / d).rglob("*.py"))
NUMBER = r"\d+(?:[.,]\d+)*"
MEASURED = {
    "a step or solve time": rf"{NUMBER}(?:\s?-\s?{NUMBER})?\s?(?:ms|us|µs|ns)\b",
    "a speed-up": rf"{NUMBER}(?:\s?-\s?{NUMBER})?\s?(?:%|x)\s+(?:faster|slower|less|more)\b",
    "a run time in minutes": rf"{NUMBER}(?:\s?-\s?{NUMBER})?\s?(?:-\s?)?(?:minutes?|min)\b",
    "an approximate error": rf"~\s?{NUMBER}(?:e-?\d+)?\s?(?:m|N)\b",
    "a range of factors": rf"{NUMBER}\s?-\s?{NUMBER}\s?x\b",
}
# a bound, not a measurement: a target (<= 8 us) or a limit (at least 1 us)
LIMIT = re.compile(r"(?:<=|>=|≤|≥|<|>|\bat (?:least|most))\s*$", re.I)


def prose(text: str) -> str:
    """The text without code blocks, inline code and double-quoted passages (the paper's)."""
    text = re.sub(r"^```.*?^```", "", text, flags=re.S | re.M)
    text = re.sub(r"`[^`\n]*`", "", text)
    return re.sub(r'"[^"]{0,300}"', "", text)


def measured_numbers(text: str) -> list[str]:
    text = prose(text)
    return [
        f"{what}: {m.group(0)!r}"
        for what, pattern in MEASURED.items()
        for m in re.finditer(pattern, text, flags=re.I)
        if not LIMIT.search(text[max(0, m.start() - 12) : m.start()])
    ]


def code_prose(source: str) -> str:
    """A module's docstrings (module, classes, functions) and comments, one after the other."""
    nodes = (ast.Module, ast.ClassDef, ast.FunctionDef, ast.AsyncFunctionDef)
    docs = [ast.get_docstring(n, clean=False) for n in ast.walk(ast.parse(source))
            if isinstance(n, nodes)]  # fmt: skip
    tokens = tokenize.generate_tokens(io.StringIO(source).readline)
    comments = [t.string for t in tokens if t.type == tokenize.COMMENT]
    return "\n".join([*(d for d in docs if d), *comments])


@pytest.mark.parametrize("page", PAGES, ids=lambda p: p.name)
def test_no_measured_number_in_the_prose(page: Path) -> None:
    assert measured_numbers(page.read_text()) == [], page


@pytest.mark.parametrize("module", CODE, ids=lambda p: str(p.relative_to(ROOT)))
def test_no_measured_number_in_the_code_docstrings_or_comments(module: Path) -> None:
    assert measured_numbers(code_prose(module.read_text())) == [], module


def test_the_code_check_reads_docstrings_and_comments_only() -> None:
    source = (
        '"""A step takes 8-10 us here."""\n'
        "def f():\n"
        '    """Lands at x ~1.08 m."""\n'
        '    return "36 us"  # about 2 minutes, 1.5-3x at 2 workers\n'
    )
    found = measured_numbers(code_prose(source))
    assert len(found) == 4, found  # not the string the code returns
    assert measured_numbers("median <= 8 us, at least 1 us, batched >= 8x faster") == []


def test_the_check_finds_what_it_looks_for() -> None:
    found = measured_numbers(
        "The step is 33-36% slower than the MPC's, 16-22 us, about 2.5-3 minutes in all, "
        "and 1.5x faster."
    )
    assert len(found) == 4, found
    assert measured_numbers('The paper says "89.5% less time". `run --budget 5 ms`') == []
    assert measured_numbers("At T = 0.01 s for 100 s, 95% confidence intervals.") == []
