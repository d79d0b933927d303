"""`python -m workbench {list,run,compare,report,bench,...}`.

User errors (bad arguments, scenario files, controller options) end with one line naming the
field, the value and the allowed range, exit status 2 and no traceback; `--debug` shows it.
Subcommands other than `list` and `run` live in their own modules, each with
`configure(parser)` and `execute(args) -> int`, so this file stays a dispatcher.
"""

from __future__ import annotations

import argparse
import importlib
import sys
import traceback
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from controllers.base import AXES
from workbench.errors import USER_ERRORS, UserError
from workbench.sim.scenario import (
    Scenario,
    builtin_scenario,
    builtin_scenarios,
    load_scenario,
)

# subcommand -> module providing configure(parser) and execute(args)
COMMAND_MODULES = {
    "compare": "workbench.cli.compare",
    "report": "workbench.cli.report",
    "bench": "workbench.cli.bench",
    "study": "workbench.cli.study",
    "new-controller": "workbench.cli.new_controller",
}
COMMAND_HELP = {
    "compare": "run the paper's experiments and write the HTML report",
    "report": "re-render the report from reports/data without simulating",
    "bench": "per-step compute-time benchmark -> reports/bench.json",
    "study": "run a study file (TOML): your scenarios, controllers, sweeps -> HTML report",
    "new-controller": "write a skeleton controller file that runs as is",
}


def parse_option(text: str) -> tuple[str, str]:
    """'key=value' -> (key, value); values stay strings until the controller converts them."""
    key, sep, value = text.partition("=")
    if not sep or not key.strip():
        raise UserError(f"--controller-opt {text!r}: expected key=value")
    return key.strip(), value.strip()


def resolve_scenario(text: str) -> Scenario:
    """A built-in name or a path to a TOML file."""
    if text.endswith(".toml") or Path(text).exists():
        return load_scenario(text)
    return builtin_scenario(text)


def add_controller_arguments(parser: argparse.ArgumentParser, multiple: bool) -> None:
    help_ctrl = "controller name (see `list`) or path/to/file.py:ClassName"
    if multiple:
        parser.add_argument("--controller", action="append", default=[], help=help_ctrl)
    else:
        parser.add_argument("--controller", required=True, help=help_ctrl)
    parser.add_argument(
        "--controller-opt",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="controller option (repeatable), e.g. n_ensemble=50",
    )
    parser.add_argument("--mpc-backend", default=None, help="QP backend of the MPC controller")


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="python -m workbench",
        description="auv-workbench: reproduce Liu & Li (2021), AUV position control under noise.",
    )
    parser.add_argument("--debug", action="store_true", help="show tracebacks for errors")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    sub.required = True

    p_list = sub.add_parser("list", help="list scenarios and controllers")
    p_list.add_argument(
        "--controller", action="append", default=[], help="also load path/to/file.py:ClassName"
    )
    p_list.add_argument("--verbose", action="store_true", help="show each controller's options")

    p_run = sub.add_parser("run", help="one run: scenario x controller x seed")
    p_run.add_argument("--scenario", default="paper-case1", help="built-in name or a TOML file")
    add_controller_arguments(p_run, multiple=False)
    p_run.add_argument("--seed", type=int, default=None, help="seed (default: the scenario's)")
    p_run.add_argument("--out", default=None, help="save the trace (.npz)")
    p_run.add_argument("--step-budget-ms", type=float, default=None, help="per-step time limit")

    for name, module in COMMAND_MODULES.items():
        p = sub.add_parser(name, help=COMMAND_HELP[name])
        mod = importlib.import_module(module)
        mod.configure(p)
        p.set_defaults(execute=mod.execute)
    return parser


def controller_options(args: argparse.Namespace) -> dict[str, Any]:
    opts = dict(parse_option(o) for o in args.controller_opt)
    if getattr(args, "mpc_backend", None):
        opts["backend"] = args.mpc_backend
    return opts


def cmd_list(args: argparse.Namespace) -> int:
    from workbench.sim.registry import controller_entries, describe

    entries = controller_entries(args.controller)  # first: a clash fails before any output
    print("Scenarios (built-in):")
    for name, sc in builtin_scenarios().items():
        noise = f"case {sc.noise_case}" if sc.noise_case else "custom noise"
        print(f"  {name:<18} T={sc.T:g} s, {sc.duration:g} s, {noise}, digest {sc.digest()}")
    print("Controllers:")
    for entry in entries.values():
        print(f"  {entry.name:<18} {entry.source}")
        if args.verbose:
            for option, kind, default in describe(entry):
                print(f"      {option:<22} {kind:<40} default {default}")
    return 0


def cmd_run(args: argparse.Namespace) -> int:
    from workbench.sim.metrics import run_metrics
    from workbench.sim.registry import (
        ControllerSpec,
        controller_entries,
        make_controller,
        options_from_text,
    )
    from workbench.sim.runner import run

    scenario = resolve_scenario(args.scenario)
    entries = controller_entries([args.controller])
    name = entry_name(args.controller, entries)
    if name not in entries:
        make_controller(ControllerSpec(name), entries)  # the one-line "unknown; available" error
    options = options_from_text(entries[name], controller_options(args))
    controller = make_controller(ControllerSpec(name, options), entries)
    if args.seed is not None and args.seed < 0:
        raise UserError(f"--seed={args.seed}: allowed integers >= 0")
    budget = None if args.step_budget_ms is None else args.step_budget_ms / 1e3
    trace = run(scenario, controller, seed=args.seed, step_budget_s=budget)
    m = run_metrics(trace)
    print(
        f"scenario {scenario.name} (digest {scenario.digest()}), controller {trace.controller}, "
        f"seed {trace.seed}: {trace.status}" + (f" ({trace.reason})" if trace.reason else "")
    )
    if trace.status != "ok":
        where = f" at t = {trace.fail_time:g} s" if trace.fail_time is not None else ""
        print(f"  {trace.status}{where}; controller from {entries[name].source}", file=sys.stderr)
    if trace.used_oracle:
        print("NOTE: this controller used the simulator's true velocity (oracle channel).")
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
    if args.out:
        trace.save(args.out)
        print(f"  trace saved to {args.out}")
    return 0 if trace.status == "ok" else 1


def entry_name(text: str, entries: dict) -> str:
    """The registry name for a --controller argument (a name, or the file form path:Class)."""
    if text in entries:
        return text
    for entry in entries.values():
        if entry.source.endswith(text) or getattr(entry, "origin", None) == text:
            return entry.name
    return text


def main(argv: Sequence[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    debug = "--debug" in argv
    try:
        parser = build_parser()
        args = parser.parse_args(argv)
        if args.command == "list":
            return cmd_list(args)
        if args.command == "run":
            return cmd_run(args)
        return int(args.execute(args) or 0)
    except USER_ERRORS as exc:
        if debug:
            traceback.print_exc()
        print(f"error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    raise SystemExit(main())
