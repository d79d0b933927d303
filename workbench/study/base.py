"""A study: a set of cells (experiments) that owns its report section.

The paper's tables, the beyond-the-paper grids and a researcher's TOML study are all studies:
the engine (`workbench.study.engine`) runs the cells of any study, and the report renders each
study with the section renderer its `section` names (`workbench.report.sections`), so a new
kind of study adds a renderer and never edits the report module.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from workbench.study.experiments import Experiment


@dataclass(frozen=True)
class Study:
    """`section` is the report section kind; `meta` is plain JSON data for its renderer."""

    name: str
    title: str
    section: str
    experiments: tuple[Experiment, ...]
    description: str = ""
    meta: dict[str, Any] = field(default_factory=dict)

    def only(self, names: set[str]) -> Study:
        """The same study restricted to the named experiments (`compare --only`)."""
        kept = tuple(e for e in self.experiments if e.name in names)
        return Study(self.name, self.title, self.section, kept, self.description, self.meta)


def study_to_dict(study: Study) -> dict[str, Any]:
    """A study as manifest data: the report finds its experiments by name."""
    return {
        "name": study.name,
        "title": study.title,
        "section": study.section,
        "description": study.description,
        "experiments": [e.name for e in study.experiments],
        "meta": study.meta,
    }
