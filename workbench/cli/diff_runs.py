"""`python -m workbench diff-runs OLD NEW`: do two reports agree, run for run?

Reads each directory's `data/runs.csv` (or a runs.csv given directly), pairs the runs by what
they are (scenario digest, controller name, label, seed; the spec key too where that is needed
to tell two cells apart: it changes when a controller's options change form, so it is not used
otherwise) and compares every accuracy column: status, RMS, largest error, effort, saturation,
largest command, the failure time. Compute-time and wall-time columns are never compared (they
are the machine's, not the run's). Exit status 0 when every paired run agrees within the
tolerance and both sides hold the same runs, 1 otherwise; the output names each difference.
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from workbench.errors import UserError

ACCURACY_PREFIXES = ("rms_", "max_err_", "effort", "saturation", "max_abs_tau", "fail_time")
IDENTITY = ("scenario_digest", "spec_name", "label", "seed")


def configure(parser: argparse.ArgumentParser) -> None:
    parser.description = __doc__.splitlines()[0].split(": ", 1)[1]
    parser.add_argument("old", help="report directory (or its runs.csv)")
    parser.add_argument("new", help="report directory (or its runs.csv)")
    parser.add_argument(
        "--tolerance",
        type=float,
        default=0.0,
        help="largest relative difference allowed (default 0: bit for bit)",
    )
    parser.add_argument("--show", type=int, default=10, help="differences listed (default 10)")


def read_runs(text: str) -> Any:
    import pandas as pd

    path = Path(text)
    if path.is_dir():
        path = path / "data" / "runs.csv"
    try:
        return pd.read_csv(path)
    except (OSError, ValueError) as exc:
        raise UserError(f"{text!r}: cannot read {path} ({type(exc).__name__}: {exc})") from None


def accuracy_columns(frame: Any) -> list[str]:
    return [c for c in frame.columns if c.startswith(ACCURACY_PREFIXES)]


def pair_key(old: Any, new: Any) -> list[str]:
    """The identity columns that pair runs one to one on both sides."""
    for key in (list(IDENTITY), [*IDENTITY, "spec_key"]):
        if all(c in f.columns for f in (old, new) for c in key) and not any(
            f.duplicated(key).any() for f in (old, new)
        ):
            return key
    raise UserError("the runs cannot be paired: identity columns missing or not unique")


def differences(old: Any, new: Any, tolerance: float) -> tuple[list[str], int]:
    """Lines describing each difference, and the number of runs paired."""
    import numpy as np

    key = pair_key(old, new)
    compared = sorted(set(accuracy_columns(old)) & set(accuracy_columns(new)))
    keep = [*key, *(["status"] if "status" in old and "status" in new else []), *compared]
    old, new = old[keep], new[keep]  # only what is compared: a narrow merge, one block a type
    merged = old.merge(new, on=key, how="outer", suffixes=("_old", "_new"), indicator=True)
    lines = [
        f"only in {'OLD' if side == 'left_only' else 'NEW'}: "
        + ", ".join(f"{k}={row[k]}" for k in key)
        for side in ("left_only", "right_only")
        for _, row in merged[merged["_merge"] == side].iterrows()
    ]
    both = merged[merged["_merge"] == "both"]
    if "status_old" in both and "status_new" in both:
        changed = both[both["status_old"] != both["status_new"]]
        for _, row in changed.iterrows():
            who = ", ".join(f"{k}={row[k]}" for k in key)
            lines.append(f"status {row['status_old']} -> {row['status_new']}: {who}")
    for col in compared:
        a = both[f"{col}_old"].to_numpy(float)
        b = both[f"{col}_new"].to_numpy(float)
        same_nan = np.isnan(a) & np.isnan(b)
        scale = np.maximum(np.abs(a), np.abs(b))
        with np.errstate(invalid="ignore"):
            rel = np.where(scale > 0, np.abs(a - b) / np.where(scale > 0, scale, 1.0), 0.0)
        bad = ~same_nan & ((np.isnan(a) != np.isnan(b)) | (rel > tolerance))
        for i in np.flatnonzero(bad):
            row = both.iloc[i]
            who = ", ".join(f"{k}={row[k]}" for k in key)
            change = f"{float(a[i])!r} -> {float(b[i])!r} (relative {rel[i]:.3g})"
            lines.append(f"{col}: {change}: {who}")
    return lines, len(both)


def execute(args: argparse.Namespace) -> int:
    if not args.tolerance >= 0:
        raise UserError(f"--tolerance={args.tolerance!r}: allowed a number >= 0")
    old, new = read_runs(args.old), read_runs(args.new)
    lines, paired = differences(old, new, args.tolerance)
    columns = sorted(set(accuracy_columns(old)) & set(accuracy_columns(new)))
    print(
        f"diff-runs: {paired} runs paired, {len(columns)} accuracy columns compared "
        f"(relative tolerance {args.tolerance:g}): {len(lines)} differences"
    )
    for line in lines[: max(0, args.show)]:
        print(f"  {line}")
    if len(lines) > args.show:
        print(f"  ... and {len(lines) - args.show} more")
    return 0 if not lines else 1
