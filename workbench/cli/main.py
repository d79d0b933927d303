"""`python -m workbench {list,run,compare,report,bench,...}`.

User errors (bad arguments, scenario files, controller options) end with one line naming the
field, the value and the allowed range, exit status 2 and no traceback; `--debug` shows it.
Standard output that cannot be written (closed, full, read-only) is one line and exit status 1
(workbench.cli.output); a closed pipe (`| head`) ends quietly with 141, Ctrl-C with 130.
Subcommands other than `list` and `run` live in their own modules, each with
`configure(parser)` and `execute(args) -> int`, so this file stays a dispatcher.
"""

from __future__ import annotations

import argparse
import importlib
import json
import math
import sqlite3
import sys
import traceback
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from controllers.base import AXES
from workbench.cli import checks, output
from workbench.errors import USER_ERRORS, UserError, did_you_mean
from workbench.sim import interrupts
from workbench.sim.registry import entry_name
from workbench.sim.scenario import (
    Scenario,
    builtin_scenario,
    builtin_scenarios,
    load_scenario,
)

# subcommand -> module providing configure(parser) and execute(args)
COMMAND_MODULES = {
    "plot": "workbench.cli.plot",
    "check-controller": "workbench.cli.check_controller",
    "docs": "workbench.cli.docs",
    "compare": "workbench.cli.compare",
    "report": "workbench.cli.report",
    "bench": "workbench.cli.bench",
    "study": "workbench.cli.study",
    "new-controller": "workbench.cli.new_controller",
    "diff-runs": "workbench.cli.diff_runs",
    "query": "workbench.cli.query",
}
COMMAND_HELP = {
    "plot": "plot one saved trace (.npz): 3D path, tracking, error and command vs time",
    "check-controller": "check a controller against the interface contract before long runs",
    "docs": "write docs/reference.md from the code (scenario fields, references, options)",
    "compare": "run the paper's experiments and write the HTML report",
    "report": "re-render the report from reports/data without simulating",
    "bench": "per-step compute-time benchmark -> reports/bench.json",
    "study": "run a study file (TOML): your scenarios, controllers, sweeps -> HTML report",
    "new-controller": "write a skeleton controller file that runs as is",
    "diff-runs": "compare the accuracy columns of two reports, run for run",
    "query": "run a read-only SQL query on an output directory's results database",
}


def parse_option(text: str) -> tuple[str, str, str]:
    """'[NAME.][estimator.]key=value' -> (NAME or '', key or 'estimator.key', value); values
    stay strings until the controller converts them.

    Option names never contain a dot, so the dots separate NAME and the word `estimator`, which
    always means the estimator's own options (estimator_options): `estimator.q_scale=0.1` for
    the one controller given, `tdc.estimator.q_scale=0.1` for one of several, `tdc.reading=...`
    for the law's own option."""
    key, sep, value = text.partition("=")
    parts = [p.strip() for p in key.split(".")]
    target, rest = "", parts
    if len(parts) == 3 or (len(parts) == 2 and parts[0] != "estimator"):
        target, rest = parts[0], parts[1:]
    ok = sep and all(parts) and len(rest) in (1, 2)
    if len(rest) == 2 and rest[0] != "estimator":
        ok = False
    if not ok:
        raise UserError(
            f"--controller-opt {text!r}: expected key=value, estimator.key=value, "
            "NAME.key=value or NAME.estimator.key=value"
        )
    return target, ".".join(rest), value.strip()


def option_texts(texts: list[str], names: list[str]) -> dict[str, dict[str, str]]:
    """`--controller-opt` strings per controller name.

    `NAME.key=value` addresses controller NAME (one of `names`); the bare `key=value` is allowed
    only when a single controller is given (it used to apply to all, silently)."""
    out: dict[str, dict[str, str]] = {name: {} for name in names}
    for text in texts:
        target, key, value = parse_option(text)
        if not names:
            raise UserError(f"--controller-opt {text!r}: no --controller given to apply it to")
        if not target:
            if len(set(names)) > 1:
                raise UserError(
                    f"--controller-opt {text!r}: {len(set(names))} controllers given "
                    f"({', '.join(names)}); write NAME.{key}={value} to pick one"
                )
            target = names[0]
        if target not in out:
            raise UserError(
                f"--controller-opt {text!r}: controller {target!r} is not among the "
                f"--controller given ({', '.join(names)})" + did_you_mean(target, names)
            )
        if key in out[target]:
            raise UserError(
                f"--controller-opt {text!r}: option {key!r} of {target!r} is already given "
                f"({key}={out[target][key]}); give each option once"
            )
        out[target][key] = value
    return out


def resolve_scenario(text: str) -> Scenario:
    """A built-in name or a path to a TOML file."""
    if not text.strip():
        raise UserError(f"--scenario={text!r}: give a built-in name (see `list`) or a TOML file")
    if Path(text).is_dir():
        raise UserError(f"--scenario={text!r}: is a directory; give a TOML file or a built-in name")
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
        metavar="[NAME.][estimator.]KEY=VALUE",
        help="controller option (repeatable), e.g. reading=literal; estimator.n_ensemble=50 is "
        "an option of the controller's estimator (its estimator_options); NAME.KEY=VALUE and "
        "NAME.estimator.KEY=VALUE address one of several controllers",
    )
    parser.add_argument("--mpc-backend", default=None, help="QP backend of the MPC controller")


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="python -m workbench",
        description="auv-workbench: reproduce Liu & Li (2021), AUV position control under noise.",
    )
    parser.add_argument(
        "--debug",
        action="store_true",
        help="show tracebacks: of user errors and of a controller that raised (anywhere on the "
        "line, before or after the command)",
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    sub.required = True

    p_list = sub.add_parser("list", help="list scenarios and controllers")
    p_list.add_argument(
        "--controller", action="append", default=[], help="also load path/to/file.py:ClassName"
    )
    p_list.add_argument(
        "--verbose",
        action="store_true",
        help="show each controller's and estimator's options and which have a batch version",
    )

    p_run = sub.add_parser("run", help="one run: scenario x controller x seed")
    p_run.add_argument("--scenario", default="paper-case1", help="built-in name or a TOML file")
    add_controller_arguments(p_run, multiple=False)
    p_run.add_argument("--seed", type=int, default=None, help="seed (default: the scenario's)")
    p_run.add_argument(
        "--out", default=None, help="save the trace: .npz (lossless, for `plot`) or .csv (a table)"
    )
    p_run.add_argument(
        "--json",
        action="store_true",
        help="print one JSON object on stdout (the metrics row and the options in force)",
    )
    p_run.add_argument("--step-budget-ms", type=float, default=None, help="per-step time limit")
    p_run.add_argument(
        "--run-deadline-s",
        type=float,
        default=None,
        help="a run still going after this many seconds (construction, reset and steps) is "
        f"stopped and reported as failed (default {checks.RUN_DEADLINE_S:g})",
    )

    for name, module in COMMAND_MODULES.items():
        p = sub.add_parser(name, help=COMMAND_HELP[name])
        mod = importlib.import_module(module)
        mod.configure(p)
        p.set_defaults(execute=mod.execute)
    return parser


def controller_options(args: argparse.Namespace, name: str) -> dict[str, str]:
    """The `--controller-opt` texts of the single controller of `run` (plus --mpc-backend)."""
    opts = option_texts(args.controller_opt, [name])[name]
    if getattr(args, "mpc_backend", None):
        opts["backend"] = args.mpc_backend
    return opts


def cmd_list(args: argparse.Namespace) -> int:
    from controllers.estimator_registry import estimator_entries
    from workbench.sim.registry import (
        batch_support,
        controller_entries,
        describe,
        describe_estimator,
    )

    entries = controller_entries(args.controller)  # first: a clash fails before any output
    estimators = estimator_entries()
    print("Scenarios (built-in):")
    for name, sc in builtin_scenarios().items():
        noise = f"case {sc.noise_case}" if sc.noise_case else "custom noise"
        print(f"  {name:<18} T={sc.T:g} s, {sc.duration:g} s, {noise}, digest {sc.digest()}")
    from workbench.sim.vehicles import presets

    print('Vehicles (vehicle = "NAME" in a scenario):')
    for preset in presets().values():
        p = preset.params
        masses = f"m={p.m:g} kg, M=({p.m_u:g}, {p.m_v:g}, {p.m_w:g}) kg"
        print(f"  {preset.name:<18} {masses}; {preset.description}")
    print("Controllers:")
    for entry in entries.values():
        print(f"  {entry.name:<18} {entry.source}")
        if args.verbose:
            print(f"      batch version: {batch_support(entry)}")
            for option, kind, default in describe(entry):
                if kind == "deprecated":
                    print(f"      {option:<22} deprecated: write {default}")
                else:
                    print(f"      {option:<22} {kind:<40} default {default}")
    print("Estimators (the estimator option of a law; their own options in estimator_options):")
    for entry in estimators.values():
        print(f"  {entry.name:<18} {entry.source}")
        if args.verbose:
            print(f"      {entry.description}")
            batch = "yes" if entry.batch_class is not None else "no: its laws run per seed"
            fast = "yes" if entry.has_fast_path else "no: update wrapped"
            print(f"      batch version: {batch}; plain-float fast path: {fast}")
            rows = describe_estimator(entry)
            print("      its options (estimator_options.KEY):" if rows else "      no options")
            for option, kind, default in rows:
                print(f"      {option:<22} {kind:<40} default {default}")
    return 0


TRACE_SUFFIXES = (".npz", ".csv")


def cmd_run(args: argparse.Namespace) -> int:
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


def split_debug(argv: Sequence[str]) -> tuple[list[str], bool]:
    """`--debug` is accepted anywhere on the line (before or after the command), so it is
    taken out before parsing; a `--debug` after a bare `--` is left alone."""
    argv = list(argv)
    end = argv.index("--") if "--" in argv else len(argv)
    debug = "--debug" in argv[:end]
    return [a for i, a in enumerate(argv) if not (i < end and a == "--debug")], debug


def main(argv: Sequence[str] | None = None) -> int:
    argv, debug = split_debug(sys.argv[1:] if argv is None else argv)
    if sys.stdout is None:  # started with stdout closed (`>&-`): nowhere to write results
        print(
            "error: standard output is closed; redirect it instead (> /dev/null)", file=sys.stderr
        )
        return 1
    restore = interrupts.install()  # only a SIGINT to this process is an interrupt
    stdout = sys.stdout
    sys.stdout = output.GuardedStdout(stdout)
    notes = output.print_notes()
    args = None
    try:
        parser = build_parser()
        args = parser.parse_args(argv)
        args.debug = debug
        if args.command == "list":
            rc = cmd_list(args)
        elif args.command == "run":
            rc = cmd_run(args)
        else:
            rc = int(args.execute(args) or 0)
        sys.stdout.flush()  # here, so a closed pipe is caught below, not at interpreter exit
        return rc
    except USER_ERRORS as exc:
        if debug:
            traceback.print_exc()
        print(f"error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:
        output.quiet_stdout()  # `run ... | head`: the reader left; end quietly, as POSIX tools do
        return 141
    except output.StdoutError as exc:  # `> /dev/full`, a closed descriptor: say so, in one line
        output.quiet_stdout()
        print(f"error: cannot write to standard output: {exc.strerror}", file=sys.stderr)
        return 1
    except (OSError, sqlite3.Error) as exc:
        from workbench.study.store.space import out_of_space, space_text

        if not out_of_space(exc):
            raise
        if debug:
            traceback.print_exc()
        out = getattr(args, "out", None)  # the file the command was writing, as given
        where = getattr(exc, "filename", None) or (f"--out={out!r}" if out else "an output")
        print(f"error: {space_text(where, exc)}", file=sys.stderr)  # e.g. plot -o, docs --out
        return 1
    finally:
        sys.stdout = stdout
        notes()
        restore()


if __name__ == "__main__":
    raise SystemExit(main())
