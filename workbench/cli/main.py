"""`python -m workbench {list,run,compare,report,bench,...}`.

User errors (bad arguments, scenario files, controller options) end with one line naming the
field, the value and the allowed range, exit status 2 and no traceback; `--debug` shows it.
Standard output that cannot be written (closed, full, read-only) is one line and exit status 1
(workbench.cli.output); a closed pipe (`| head`) ends quietly with 141, Ctrl-C with 130.
Every subcommand lives in its own module, with `configure(parser)` and `execute(args) -> int`,
so this file stays a dispatcher.
"""

from __future__ import annotations

import argparse
import importlib
import sqlite3
import sys
import traceback
from collections.abc import Sequence

from workbench.cli import output
from workbench.errors import USER_ERRORS
from workbench.sim import interrupts

# subcommand -> module providing configure(parser) and execute(args)
COMMAND_MODULES = {
    "list": "workbench.cli.listing",
    "run": "workbench.cli.run",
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
    "list": "list scenarios and controllers",
    "run": "one run: scenario x controller x seed",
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

    for name, module in COMMAND_MODULES.items():
        p = sub.add_parser(name, help=COMMAND_HELP[name])
        mod = importlib.import_module(module)
        mod.configure(p)
        p.set_defaults(execute=mod.execute)
    return parser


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
