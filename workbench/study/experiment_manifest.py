"""An experiment as the manifest holds it: plain JSON data with each cell's run ids, which is
all `report` needs without simulating."""

from __future__ import annotations

import dataclasses
from typing import Any

from workbench.study.experiments import Cell, Experiment


def cell_run_ids(cell: Cell, version: str) -> list[str]:
    """The cell's run ids; a plug-in's source enters its own cells' ids only
    (`workbench.study.controller_version`)."""
    from workbench.study.controller_version import spec_version
    from workbench.study.results import run_id

    digest, key = cell.scenario.digest(), cell.spec.key()
    version = spec_version(version, cell.spec)
    return [run_id(digest, key, s, version) for s in cell.seeds]


def cell_to_dict(cell: Cell, version: str) -> dict[str, Any]:
    """A cell as plain JSON data for the manifest (what `report` needs without simulating)."""
    ids = cell_run_ids(cell, version)
    sc = cell.scenario
    return {
        "labels": dict(cell.labels),
        "scenario": sc.name,
        "scenario_digest": sc.digest(),
        "T": sc.T,
        "duration": sc.duration,
        "steady_start": sc.steady_start,
        "spec": {"name": cell.spec.name, "options": dict(cell.spec.options)},
        "label": cell.spec.display,
        "spec_key": cell.spec.key(),
        "seeds": list(cell.seeds),
        "run_ids": [] if cell.unavailable else ids,
        "trace_run_id": ids[0] if cell.traced and ids and not cell.unavailable else None,
        "paper": cell.paper,
        "unavailable": cell.unavailable,
    }


def experiment_to_dict(exp: Experiment, version: str) -> dict[str, Any]:
    return {
        "name": exp.name,
        "title": exp.title,
        "paper_ref": exp.paper_ref,
        "kind": exp.kind,
        "paper_rms": exp.paper_rms,
        "note": exp.note,
        "part": exp.part,
        "verdict": exp.verdict,
        "figures": [dataclasses.asdict(f) for f in exp.figures],
        "cells": [cell_to_dict(c, version) for c in exp.cells],
        **({"reference": True} if exp.reference else {}),  # a study's hidden reference
    }
