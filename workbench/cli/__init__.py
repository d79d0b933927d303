"""The command line (`python -m workbench ...`): the only layer that prints."""

from workbench.cli.main import main

__all__ = ["main"]
