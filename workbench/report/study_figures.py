"""Figures of a researcher's study: a metric vs each swept value (mean, 95% CI), built with the
helpers of workbench.report.figures (fixed margins, byte-identical SVG)."""

from __future__ import annotations

from typing import Any

import numpy as np
import pandas as pd
from matplotlib.figure import Figure

from workbench.report.figures import new_figure
from workbench.report.study_tables import unit


def _text(v: Any) -> str:
    if isinstance(v, list):
        return ", ".join(map(str, v))
    return f"{v:g}" if isinstance(v, float) else str(v)


def fig_sweep(
    table: pd.DataFrame, field: str, values: list[Any], columns: list[str], title: str
) -> Figure:
    """One panel per metric column; x = the swept values (in file order, evenly spaced), one
    line per combination of the other labels (scenario, other sweeps, controller)."""
    n = len(columns)
    fig = new_figure(3.8 * n, 3.8, left=0.08, right=0.98, bottom=0.3, top=0.86, wspace=0.3)
    others = [c for c in _label_cols(table) if c != field]
    xs = np.arange(len(values))
    keys = [_text(v) for v in values]
    for i, col in enumerate(columns):
        ax = fig.add_subplot(1, n, i + 1)
        for j, (name, group) in enumerate(table.groupby(others, sort=False)):
            by = {_text(v): r for v, (_, r) in zip(group[field], group.iterrows(), strict=True)}
            mean = np.array([by[k][f"{col}_mean"] if k in by else np.nan for k in keys], float)
            lo = np.array([by[k][f"{col}_lo"] if k in by else np.nan for k in keys], float)
            hi = np.array([by[k][f"{col}_hi"] if k in by else np.nan for k in keys], float)
            err = np.vstack([np.nan_to_num(mean - lo), np.nan_to_num(hi - mean)])
            label = ", ".join(map(str, name if isinstance(name, tuple) else (name,)))
            ax.errorbar(
                xs + 0.03 * j, mean, yerr=err, capsize=2, lw=0.9, marker="o", ms=3, label=label
            )
        ax.set_xticks(xs)
        ax.set_xticklabels(keys, rotation=30)
        ax.set_xlabel(field)
        u = unit(col)
        ax.set_ylabel(f"{col}" + (f" ({u})" if u else ""))
        if i == 0:
            ax.legend(fontsize=5, loc="upper left")
    fig.suptitle(title)
    return fig


def _label_cols(table: pd.DataFrame) -> list[str]:
    stop = list(table.columns).index("scenario_digest")
    return list(table.columns[:stop])
