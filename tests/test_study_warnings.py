"""The warning on diverged runs, on a study built to trigger it: a controller that pushes the
vehicle away from the reference beyond the scenario's divergence bound, beside a TDC that
stays inside it (the other warnings: tests/test_verdict.py)."""

from __future__ import annotations

from pathlib import Path

import pandas as pd

from tests.test_verdict import HELPERS, SHORT, run_study, text_of

# the push's largest error passes 6 m within the 4 s run; TDC's and zero force's stay below it
BOUNDED = SHORT.replace("steady_start = 2.0", "steady_start = 2.0\ndivergence_bound = 6.0")


def test_diverged_runs_warn_with_where_and_what_to_change(tmp_path: Path) -> None:
    push = HELPERS / "verdict_controllers.py"
    text = BOUNDED.replace("seeds = 3", "seeds = 2") + (
        f'[[controller]]\nlabel = "push"\nname = "{push}:PushAway"\n'
    )
    out = run_study(tmp_path, text, "diverges")
    runs = pd.read_csv(out / "data" / "runs.csv")
    diverged = runs[runs["status"] == "diverged"]
    assert set(diverged["controller"]) == {"push_away"} and len(diverged) == 2
    warnings = text_of(out, "warnings")
    assert "2 runs diverged: push (seeds 0, 1)" in warnings
    assert "a smaller sampling time T" in warnings
    assert "runs failed" not in warnings and "TDC (seeds" not in warnings
