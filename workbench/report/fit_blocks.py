"""The blocks that show a fit's outcome: the fit study's own section and the paper report's
"Reproducing the paper" section draw the same summary (`workbench.report.fit_outcome`)."""

from __future__ import annotations

import math
from typing import Any

import pandas as pd

from workbench.report.blocks import Block, Writer, bullet_list, fmt, heading, para, verdict_block
from workbench.report.fit_outcome import confirmed, grid_scores, steady_start, value_effects
from workbench.report.tables import Results
from workbench.report.yardsticks import CONTROLLER_NAMES
from workbench.study.fit_readings import doc_of
from workbench.study.fit_score import BAND

TABLE_NAMES = {"table3": "Table 3", "table5": "Table 5", "table7": "Table 7"}
GRID_SHOWN = 15  # rows of a table's grid shown (all are in its CSV)


def window_text(window: str, steady: float = math.nan) -> str:
    """'whole run', 'steady (t >= 20 s)', 't >= 30 s'."""
    if window == "whole":
        return "whole run"
    if window == "steady":
        return f"steady (t >= {steady:g} s)" if math.isfinite(steady) else "steady"
    return f"t >= {window.removeprefix('from_').removesuffix('s')} s"


def summary(res: Results, meta: dict[str, Any]) -> pd.DataFrame:
    """Per (table, confirmed combination): readings, window, distance on the fit seeds and on
    the held-out seeds, typical factor, reproduce counts (all and EnKF-TDE), realizable."""
    rows = []
    for table in meta.get("tables", []):
        grid = grid_scores(res, table)
        for c in confirmed(res, meta, table):
            on_fit = grid[(grid["trial"] == c["fit_trial"]) & (grid["window"] == c["window"])]
            d = float(c["distance"])
            rows.append(
                {
                    "table": TABLE_NAMES.get(table["table"], table["table"]),
                    "what": c["what"],
                    "readings": c["readings"],
                    "window": window_text(c["window"], c["steady_start"]),
                    "distance (fit seeds)": float(on_fit["distance"].iloc[0])
                    if len(on_fit)
                    else math.nan,
                    "distance": d,
                    "typical factor": math.exp(d) if math.isfinite(d) else math.inf,
                    "reproduce": int(c["reproduce"]),
                    "values": int(c["values"]),
                    "EnKF-TDE reproduce": int(c.get("reproduce enkf_tde", 0)),
                    "EnKF-TDE values": int(c.get("values enkf_tde", 0)),
                    "realizable": bool(c["realizable"]),
                    "oracle": ", ".join(c["oracle"]),
                    "seeds": c["seeds"],
                    "runs": c["runs"],
                }
            )
    return pd.DataFrame(rows)


def sentences(table: pd.DataFrame) -> list[str]:
    """One sentence per table: the tables' readings, the closest, the closest realizable."""
    out = []
    for name, g in table.groupby("table", sort=False):
        by = {r["what"]: r for _, r in g.iterrows()}
        parts = []
        for what in ("the tables' readings", "closest", "closest realizable"):
            r = by.get(what)
            if r is None:
                continue
            real = (
                ""
                if r["realizable"]
                else f", not realizable ({r['oracle'] or 'used the true state'})"
            )
            head = what if r["readings"] == what else f"{what}: {r['readings']}"
            parts.append(
                f"{head} on the {r['window']} window, distance "
                f"{fmt(r['distance'], 3)} (a typical factor {fmt(r['typical factor'], 3)}), "
                f"{r['reproduce']} of {r['values']} values within {BAND[0]:g}-{BAND[1]:g}"
                f"{real}"
            )
        seeds = int(g["seeds"].max())
        out.append(f"{name} ({seeds} held-out seeds): " + "; ".join(parts) + ".")
    counts = []
    for what, text in (
        ("the tables' readings", "with the tables' readings"),
        ("closest", "with each table's closest combination"),
        ("closest realizable", "with each table's closest realizable one"),
    ):
        g = table[table["what"] == what]
        if len(g) and g["EnKF-TDE values"].sum():
            got, of = int(g["EnKF-TDE reproduce"].sum()), int(g["EnKF-TDE values"].sum())
            counts.append(f"{got} of {of} {text}")
    if counts:
        out.append("EnKF-TDE cells within the band over these tables: " + ", ".join(counts) + ".")
    return out


SUMMARY_COLS = [
    "table",
    "combination",
    "readings (as the tables, except)",
    "window",
    "distance, fit seeds",
    "distance, held-out seeds",
    "typical factor",
    "reproduce",
    "EnKF-TDE reproduce",
    "realizable",
]


def summary_rows(table: pd.DataFrame) -> list[list[str]]:
    return [
        [
            r["table"],
            r["what"],
            r["readings"],
            r["window"],
            fmt(r["distance (fit seeds)"], 3),
            fmt(r["distance"], 3),
            fmt(r["typical factor"], 3),
            f"{r['reproduce']}/{r['values']}",
            f"{r['EnKF-TDE reproduce']}/{r['EnKF-TDE values']}" if r["EnKF-TDE values"] else "-",
            "yes" if r["realizable"] else f"no ({r['oracle'] or 'used the true state'})",
        ]
        for _, r in table.iterrows()
    ]


def method_text(meta: dict[str, Any]) -> str:
    fit, held = meta.get("fit_seeds", []), meta.get("confirm_seeds", [])
    return (
        "Each combination of the readings the paper leaves open is run on the table's paper "
        f"cells on {len(fit)} fit seed{'s' if len(fit) != 1 else ''} and scored on every "
        "window by the distance "
        "d = sqrt(mean ln(ours/paper)^2) over the table's values (0: the paper exactly; "
        "exp(d) a typical factor; a cell with a failed or diverged run has no value, and its "
        "combination no finite distance). The tables' readings, the closest combination and "
        "the closest realizable one (no oracle choice, no run that used the true state; "
        "'position measured' is an ideal position sensor) are then re-run on "
        f"{len(held)} held-out seeds, disjoint from the fit seeds, and every number below is "
        "from those runs."
    )


def outcome_blocks(
    res: Results, meta: dict[str, Any], w: Writer, prefix: str, verdict: str | None = None
) -> list[Block]:
    """The method, one sentence per table and the summary table; with `verdict` (an id) the
    sentences come first, as the report's verdict block (a fit study's answer)."""
    table = summary(res, meta)
    if table.empty:
        return [para("The fit has no confirmed combination yet (its second pass did not run).")]
    if verdict is not None:
        head = [verdict_block(verdict, sentences(table), [], [], ""), para(method_text(meta))]
    else:
        head = [para(method_text(meta)), bullet_list(sentences(table))]
    return [
        *head,
        w.table(
            f"{prefix}summary",
            "The paper's readings fitted to its tables",
            SUMMARY_COLS,
            summary_rows(table),
            table,
            fold=False,
        ),
    ]


def table_blocks(res: Results, meta: dict[str, Any], w: Writer, prefix: str) -> list[Block]:
    """Per table: its space, the per-value ratios of the confirmed combinations and the grid."""
    blocks: list[Block] = []
    for table in meta.get("tables", []):
        name = TABLE_NAMES.get(table["table"], table["table"])
        blocks.append(heading(f"{name}: the fit", f"{prefix}{table['table']}"))
        space = "; ".join(
            f"{k} ({doc_of(k)}): {', '.join(map(str, v))}" for k, v in table["choices"].items()
        )
        blocks.append(
            para(
                f"{len(table['combinations'])} combinations x {len(table['windows'])} windows "
                f"({', '.join(window_text(x) for x in table['windows'])}). Readings: {space}."
            )
        )
        conf = confirmed(res, meta, table)
        if conf:
            frames = []
            for c in conf:
                r = c["ratios"][["controller", "noise_case", "ensemble_N", "axis", "paper"]].copy()
                r["ours"], r["ratio"] = c["ratios"]["ours"], c["ratios"]["ratio"]
                r.insert(0, "combination", c["what"])
                frames.append(r)
            ratios = pd.concat(frames, ignore_index=True)
            cols = ["combination", "controller", "case", "N", "axis", "paper (m)", "ours (m)"]
            cols.append("ours/paper")
            rows = [
                [
                    r["combination"],
                    CONTROLLER_NAMES.get(r["controller"], r["controller"]),
                    fmt(r["noise_case"]),
                    fmt(r["ensemble_N"]),
                    r["axis"],
                    fmt(r["paper"]),
                    fmt(r["ours"]),
                    fmt(r["ratio"], 3),
                ]
                for _, r in ratios.iterrows()
            ]
            blocks.append(
                w.table(
                    f"{prefix}{table['table']}_ratios",
                    f"{name}: ours/paper per value, held-out seeds",
                    cols,
                    rows,
                    ratios,
                )
            )
        grid = grid_scores(res, table)
        steady = steady_start(res, table["trials"][0])
        effects = value_effects(grid, table)
        if len(effects):
            rows = [
                [
                    r["reading"],
                    window_text(r["value"], steady)
                    if r["reading"] == "window"
                    else str(r["value"]),
                    fmt(r["best distance"], 3),
                    fmt(r["spread"], 3),
                ]
                for _, r in effects.iterrows()
            ]
            blocks.append(
                w.table(
                    f"{prefix}{table['table']}_effects",
                    f"{name}: the smallest distance reachable with each value of each reading "
                    "(fit seeds; spread: the reading's range of it)",
                    ["reading", "value", "smallest distance", "spread"],
                    rows,
                    effects,
                )
            )
        if len(grid):
            cols = ["readings (as the tables, except)", "window", "distance", "reproduce"]
            cols.append("realizable")
            rows = [
                [
                    r["readings"],
                    window_text(r["window"], steady),
                    fmt(r["distance"], 3),
                    f"{r['reproduce']}/{r['values']}",
                    "yes" if r["realizable"] else "no",
                ]
                for _, r in grid.head(GRID_SHOWN).iterrows()
            ]
            blocks.append(
                w.table(
                    f"{prefix}{table['table']}_grid",
                    f"{name}: the {GRID_SHOWN} closest of {len(grid)} (combination, window) "
                    "on the fit seeds (all in the CSV)",
                    cols,
                    rows,
                    grid,
                )
            )
    return blocks
