"""The fit's outcome in the paper report's "Reproducing the paper" section.

The fit runs apart from `compare` (`make fit`: its grid is several times the compare's EnKF
runs) into the report's subdirectory FIT_DIR, with its own results database; the paper report
reads that database (read only) and recomputes every number from its runs, naming them."""

from __future__ import annotations

from pathlib import Path

from workbench.report import fit_blocks
from workbench.report.blocks import Block, Writer, heading, para
from workbench.report.fit_outcome import fit_meta
from workbench.report.tables import Results
from workbench.study.store import DB_NAME

FIT_DIR = "fit"  # beside the report's own data/: reports/fit/ for the committed report


def fit_results(out: Path) -> Results | None:
    """The fit's results under OUT/FIT_DIR, or None when it has not run."""
    if not (out / FIT_DIR / "data" / DB_NAME).is_file():
        return None
    return Results.load(out / FIT_DIR)


def seeds_text(fit_seeds: list[int], report_seeds: list[int]) -> str:
    """How the fit's held-out seeds relate to the paper report's own."""
    if not report_seeds:
        return ""
    if fit_seeds == report_seeds:
        return (
            " Its held-out seeds are this report's, so its tables' readings are these tables' runs."
        )
    return (
        f" Its held-out seeds ({len(fit_seeds)}) are not this report's ({len(report_seeds)}): "
        "its counts for the tables' readings may differ from the tables above by seed luck."
    )


def paper_blocks(w: Writer, report_seeds: list[int] | None = None) -> list[Block]:
    blocks: list[Block] = [heading("All readings at once: the fit", "fit")]
    res = fit_results(w.out)
    meta = fit_meta(res) if res is not None else None
    if res is None or meta is None:
        blocks.append(
            para(
                f"Not run for this report: `make fit` runs the fit of the readings to Tables 3, "
                f"5 and 7 into {FIT_DIR}/ beside it, and the report shows its outcome here."
            )
        )
        return blocks
    settings = res.manifest.get("settings", {})
    blocks.append(
        para(
            "The readings above one at a time; here every combination of them, fitted to each "
            f"table. From the {len(res.runs)} runs of {FIT_DIR}/ (its data/results.sqlite, "
            f"exported to {FIT_DIR}/data/runs.csv; code version {settings.get('code_version')}"
            f"; its own report: {FIT_DIR}/index.html)."
            + seeds_text(list(meta.get("confirm_seeds", [])), list(report_seeds or []))
        )
    )
    return blocks + fit_blocks.outcome_blocks(res, meta, w, "paper_fit_")
