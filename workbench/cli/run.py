"""`python -m workbench run`: one run (scenario x controller x seed), its metrics printed as a
table or as one JSON object, its trace saved as .npz or .csv."""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path
from typing import Any

from controllers.base import AXES
from workbench.cli import checks
from workbench.cli.controller_args import add_controller_arguments, option_texts
from workbench.errors import UserError
from workbench.sim.registry import entry_name
from workbench.sim.scenario import Scenario, builtin_scenario, load_scenario


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--scenario", default="paper-case1", help="built-in name or a TOML file")
    add_controller_arguments(parser, multiple=False)
    parser.add_argument("--seed", type=int, default=None, help="seed (default: the scenario's)")
    parser.add_argument(
        "--out", default=None, help="save the trace: .npz (lossless, for `plot`) or .csv (a table)"
    )
    parser.add_argument(
        "--json",
        action="store_true",
        help="print one JSON object on stdout (the metrics row and the options in force)",
    )
    parser.add_argument("--step-budget-ms", type=float, default=None, help="per-step time limit")
    parser.add_argument(
        "--run-deadline-s",
        type=float,
        default=None,
        help="a run still going after this many seconds (construction, reset and steps) is "
        f"stopped and reported as failed (default {checks.RUN_DEADLINE_S:g})",
    )


def resolve_scenario(text: str) -> Scenario:
    """A built-in name or a path to a TOML file."""
    if not text.strip():
        raise UserError(f"--scenario={text!r}: give a built-in name (see `list`) or a TOML file")
    if Path(text).is_dir():
        raise UserError(f"--scenario={text!r}: is a directory; give a TOML file or a built-in name")
    if text.endswith(".toml") or Path(text).exists():
        return load_scenario(text)
    return builtin_scenario(text)


def controller_options(args: argparse.Namespace, name: str) -> dict[str, str]:
    """The `--controller-opt` texts of the single controller of `run` (plus --mpc-backend)."""
    opts = option_texts(args.controller_opt, [name])[name]
    if getattr(args, "mpc_backend", None):
        opts["backend"] = args.mpc_backend
    return opts


TRACE_SUFFIXES = (".npz", ".csv")


def execute(args: argparse.Namespace) -> int:
    from workbench.cli.run_one import NoTrace, print_no_trace, run_controller
    from workbench.sim.metrics import run_metrics
    from workbench.sim.registry import (
        ControllerSpec,
        controller_entries,
        make_controller,
        options_from_text,
    )

    if args.out and Path(args.out).suffix.lower() not in TRACE_SUFFIXES:
        raise UserError(f"--out={args.out!r}: allowed suffixes {', '.join(TRACE_SUFFIXES)}")
    if args.out is not None:
        checks.out_file("--out", args.out)
    budget_ms = checks.budget_ms("--step-budget-ms", args.step_budget_ms)
    deadline = checks.budget_ms("--run-deadline-s", args.run_deadline_s)  # a number > 0 or None
    deadline = checks.RUN_DEADLINE_S if deadline is None else deadline
    scenario = resolve_scenario(args.scenario)
    entries = controller_entries([args.controller])
    name = entry_name(args.controller, entries)
    if name not in entries:
        make_controller(ControllerSpec(name), entries)  # the one-line "unknown; available" error
    options = options_from_text(entries[name], controller_options(args, name))
    if args.seed is not None and not 0 <= args.seed < 2**63:
        raise UserError(f"--seed={args.seed}: allowed integers 0 <= seed < 2**63")
    budget = None if budget_ms is None else budget_ms / 1e3
    builtin = entries[name].source.startswith("built-in")  # ours run here, others in a child
    spec = ControllerSpec(name, options)
    trace = run_controller(args.controller, spec, builtin, scenario, args.seed, budget, deadline)
    if isinstance(trace, NoTrace):
        return print_no_trace(trace, name, scenario, args, entries[name].source)
    m = run_metrics(trace)
    if trace.status != "ok":
        where = f" at t = {trace.fail_time:g} s" if trace.fail_time is not None else ""
        print(f"  {trace.status}{where}; controller from {entries[name].source}", file=sys.stderr)
        if args.debug and trace.status == "failed":
            print_controller_traceback(trace)
    if args.out:
        save_trace(trace, args.out)
    if args.json:
        print(json.dumps(run_json(trace, m, scenario), sort_keys=True, default=_json_value))
        return 0 if trace.status == "ok" else 1
    print_run(trace, m, scenario)
    if args.out:
        print(f"  trace saved to {args.out}")
    return 0 if trace.status == "ok" else 1


def print_controller_traceback(trace: Any) -> None:
    """The traceback the runner kept for a controller that raised (if it kept one)."""
    text = getattr(trace, "traceback", None)
    if text:
        print(str(text).rstrip("\n"), file=sys.stderr)
    else:
        print("  (no traceback was recorded for this failure)", file=sys.stderr)


def save_trace(trace: Any, out: str) -> None:
    """.npz: lossless (reloadable, `plot`); .csv: one row per control instant."""
    try:
        if Path(out).suffix.lower() == ".csv":
            trace.to_csv(out)
        else:
            trace.save(out)
    except OSError as exc:
        raise UserError(f"--out={out!r}: cannot write the trace ({exc})") from None


def run_json(trace: Any, metrics: dict[str, Any], scenario: Scenario) -> dict[str, Any]:
    """What `run --json` prints: the metrics row, the options in force and what was run."""
    return {
        "scenario": scenario.name,
        "scenario_digest": scenario.digest(),
        "controller": trace.controller,
        "seed": trace.seed,
        "status": trace.status,
        "reason": trace.reason,
        "options": trace.controller_options,
        "metrics": {k: _finite_or_none(v) for k, v in metrics.items()},
        "info": dict(trace.info),
    }


def _finite_or_none(value: Any) -> Any:
    """JSON has no NaN or infinity: such a value is null (e.g. an empty steady window)."""
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def _json_value(obj: Any) -> Any:
    item = getattr(obj, "item", None)  # numpy scalars
    if item is not None:
        return _finite_or_none(item())
    tolist = getattr(obj, "tolist", None)
    if tolist is not None:
        return tolist()
    if isinstance(obj, (tuple, set, frozenset)):
        return list(obj)
    return str(obj)


def print_run(trace: Any, m: dict[str, Any], scenario: Scenario) -> None:
    print(
        f"scenario {scenario.name} (digest {scenario.digest()}), controller {trace.controller}, "
        f"seed {trace.seed}: {trace.status}" + (f" ({trace.reason})" if trace.reason else "")
    )
    if trace.used_oracle:
        print("NOTE: this controller used the simulator's true velocity (oracle channel).")
    if not trace.n_done:  # the errors of the initial state alone measure nothing
        print(f"  no control step was made (run wall {trace.wall_s:.2f} s): nothing to measure")
        return
    print(f"  {'':<22}" + "".join(f"{a:>10}" for a in AXES))
    print(f"  {'RMS whole run (m)':<22}" + "".join(f"{m[f'rms_whole_{a}']:>10.4f}" for a in AXES))
    ss = f"RMS t>={scenario.steady_start:g}s (m)"
    print(f"  {ss:<22}" + "".join(f"{m[f'rms_steady_{a}']:>10.4f}" for a in AXES))
    print(
        f"  per-step compute: mean {m['step_us_mean']:.1f} us, "
        f"median {m['step_us_median']:.1f} us, "
        f"p95 {m['step_us_p95']:.1f} us, max {m['step_us_max']:.1f} us; "
        f"run wall {trace.wall_s:.2f} s"
    )
    for key, value in trace.info.items():
        print(f"  {key}: {value:g}")
