"""`python -m workbench docs`: write docs/reference.md from the code (workbench.sim.docs)."""

from __future__ import annotations

import argparse
from pathlib import Path

from workbench.cli.checks import out_file


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--out", default="docs/reference.md", help="default docs/reference.md")
    parser.add_argument(
        "--check", action="store_true", help="exit 1 if the file differs (write nothing)"
    )


def execute(args: argparse.Namespace) -> int:
    from workbench.sim.docs import reference_markdown
    from workbench.study.results import atomic_write_text

    out = Path(args.out) if args.check else out_file("--out", args.out)
    text = reference_markdown()
    if args.check:
        same = out.is_file() and out.read_text() == text
        state = "up to date" if same else "out of date: run `python -m workbench docs`"
        print(f"docs: {out} is {state}")
        return 0 if same else 1
    atomic_write_text(out, text)
    print(f"docs: wrote {out}")
    return 0
