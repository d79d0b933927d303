"""The search's trials on disk: `data/search.sqlite` inside the output directory, beside the
results database, so a search survives Ctrl-C, SIGKILL and a restart.

One row per trial (study name, number, state, parameters, their distributions, value and the
sampler's own attributes, e.g. CMA-ES's optimizer state), written one transaction per round:
the round's asked trials (RUNNING, with their points) before its runs start, then the round's
results. So a round is on disk whole or not at all; a killed search leaves at most one round
RUNNING, which `--resume` runs again with the same points.

Why not optuna's own RDB storage in this file: through SQLAlchemy, one trial's ask, suggestions
and tell cost about as much as a whole TDC trial of 20 batched seeds on this machine, far over
the search's overhead budget (`make bench`, section search); optuna samples on an in-memory
study rebuilt from these rows instead (`optuna_study` gives one for optuna's own analysis).
WAL mode: readers (another process reading the history, `optuna_study(out, name)`) never block
the one writer (the output directory's lock).
"""

from __future__ import annotations

import json
import sqlite3
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Any

FILE = "search.sqlite"
SCHEMA = (
    "CREATE TABLE IF NOT EXISTS studies (study TEXT PRIMARY KEY, direction TEXT NOT NULL, "
    "sampler TEXT NOT NULL, seed INTEGER NOT NULL)",
    "CREATE TABLE IF NOT EXISTS trials (study TEXT NOT NULL, number INTEGER NOT NULL, "
    "state TEXT NOT NULL, params TEXT NOT NULL, distributions TEXT NOT NULL, value REAL, "
    "system_attrs TEXT NOT NULL, PRIMARY KEY (study, number))",
)


def _json(value: Any) -> str:
    return json.dumps(value, default=repr, sort_keys=True)


class TrialStore:
    """The trials of every study of one search (one writer at a time: the directory's lock)."""

    def __init__(self, out: Path) -> None:
        self.path = Path(out) / "data" / FILE
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.db = sqlite3.connect(self.path, timeout=60, isolation_level=None)
        self.db.execute("PRAGMA journal_mode=WAL")
        self.db.execute("PRAGMA synchronous=NORMAL")
        for statement in SCHEMA:
            self.db.execute(statement)

    def close(self) -> None:
        self.db.close()

    def study(self, name: str) -> dict[str, Any] | None:
        row = self.db.execute(
            "SELECT direction, sampler, seed FROM studies WHERE study = ?", (name,)
        ).fetchone()
        return None if row is None else {"direction": row[0], "sampler": row[1], "seed": row[2]}

    def reset(self, name: str, direction: str, sampler: str, seed: int) -> None:
        """Start the study afresh (its old trials dropped)."""
        self.db.execute("BEGIN IMMEDIATE")
        self.db.execute("DELETE FROM trials WHERE study = ?", (name,))
        self.db.execute(
            "INSERT OR REPLACE INTO studies VALUES (?, ?, ?, ?)", (name, direction, sampler, seed)
        )
        self.db.execute("COMMIT")

    def trials(self, name: str) -> list[dict[str, Any]]:
        rows = self.db.execute(
            "SELECT number, state, params, distributions, value, system_attrs FROM trials "
            "WHERE study = ? ORDER BY number",
            (name,),
        ).fetchall()
        return [
            {
                "number": n,
                "state": state,
                "params": json.loads(p),
                "distributions": json.loads(d),
                "value": v,
                "system_attrs": json.loads(a),
            }  # fmt: skip
            for n, state, p, d, v, a in rows
        ]

    def put(self, name_trials: Iterable[tuple[str, Any]]) -> None:
        """Frozen optuna trials of the named studies, in one transaction."""
        from optuna.distributions import distribution_to_json

        rows = []
        for name, t in name_trials:
            dists = {k: distribution_to_json(d) for k, d in t.distributions.items()}
            value = t.value if t.state.name == "COMPLETE" else None
            rows.append((name, t.number, t.state.name, _json(t.params), _json(dists), value,
                         _json(t.system_attrs)))  # fmt: skip
        self.db.execute("BEGIN IMMEDIATE")
        self.db.executemany("INSERT OR REPLACE INTO trials VALUES (?, ?, ?, ?, ?, ?, ?)", rows)
        self.db.execute("COMMIT")


def frozen(row: dict[str, Any]) -> Any:
    """A stored finished trial as an optuna FrozenTrial (to add to an in-memory study)."""
    import optuna
    from optuna.distributions import json_to_distribution

    dists = {k: json_to_distribution(v) for k, v in row["distributions"].items()}
    state = optuna.trial.TrialState[row["state"]]
    return optuna.trial.create_trial(
        state=state,
        params=row["params"],
        distributions=dists,
        value=row["value"] if state.name == "COMPLETE" else None,
        system_attrs=row["system_attrs"],
    )


def optuna_study(out: Path, name: str, sampler: Any = None) -> Any:
    """The stored study `name` of the search in `out` as an in-memory optuna study (its
    finished trials), for optuna's own analysis and plots."""
    import optuna

    store = TrialStore(out)
    try:
        info = store.study(name)
        if info is None:
            raise KeyError(f"{out}: no search study {name!r}")
        study = optuna.create_study(direction=info["direction"], sampler=sampler)
        for row in store.trials(name):
            if row["state"] in ("COMPLETE", "FAIL"):
                study.add_trial(frozen(row))
        return study
    finally:
        store.close()


def finished(rows: Sequence[dict[str, Any]]) -> list[dict[str, Any]]:
    return [r for r in rows if r["state"] in ("COMPLETE", "FAIL")]
