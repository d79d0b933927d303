"""`python -m workbench check-controller SPEC`: the contract, one line per check, before a
controller is put into a long study (checks in `workbench.sim.contract`).

SPEC is a registered name or path/to/file.py:ClassName; `--controller-opt key=value` sets its
options. Exit status 0 only if every check passes, 1 otherwise (2 for a bad SPEC or option).

The checks run in a child process (workbench.sim.isolation) under one deadline for them all
(`--deadline-s`, default DEADLINE_S): a controller that hangs in its constructor, reset or a
step is stopped by SIGALRM and the last line is `FAIL deadline` naming where; one stuck where
no signal reaches it (compiled code) is killed with its process a grace period later, and one
that ends its process (os._exit) is reported as such. Either way the command ends."""

from __future__ import annotations

import argparse
import math
import sys
import warnings
from typing import Any

DEADLINE_S = 120.0  # all checks together, on runs as long as the paper's transient
STOPS = ("deadline", "process")  # the last line of checks that were stopped


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("spec", help="controller name or path/to/file.py:ClassName")
    parser.add_argument(
        "--controller-opt",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="controller option (repeatable)",
    )
    parser.add_argument(
        "--duration",
        type=float,
        default=None,
        help="seconds per check run (default: the paper's transient, up to paper case 1's "
        "steady_start)",
    )
    parser.add_argument(
        "--deadline-s",
        type=float,
        default=None,
        help=f"all checks must end within this many seconds, or the controller is stopped and "
        f"the check fails naming where it hung (default {DEADLINE_S:g})",
    )


def execute(args: argparse.Namespace) -> int:
    from controllers.api import API_VERSION
    from workbench.errors import UserError
    from workbench.sim.contract import CHECKS, DURATION, Check, hung_reason, scope
    from workbench.sim.isolation import call_in_child, deadline_grace, exit_text

    duration = DURATION if args.duration is None else args.duration
    if not 0.1 <= duration <= 100:
        raise UserError(f"--duration={duration!r}: allowed range [0.1, 100] s")
    deadline = DEADLINE_S if args.deadline_s is None else args.deadline_s
    if not (math.isfinite(deadline) and 0 < deadline <= 86400):
        raise UserError(f"--deadline-s={deadline!r}: allowed range (0, 86400] s")
    checks: list[Check] = []
    where = {"now": "loading the controller"}

    def on_message(message: tuple[str, Any]) -> None:
        kind, payload = message
        if kind == "phase":
            where["now"] = payload
        elif kind == "built":  # on stderr: stdout is one line per check and the summary
            print(
                f"checked against the plug-in API {API_VERSION} (controllers.api)", file=sys.stderr
            )
        elif kind == "warning":
            print(payload, file=sys.stderr)
        else:
            checks.append(payload)
            print(payload.line(), flush=True)

    outcome = call_in_child(
        _check_in_child,
        (args.spec, list(args.controller_opt), duration, deadline),
        deadline + deadline_grace(deadline),
        on_message,
    )
    if outcome.kind == "killed":
        why = hung_reason(where["now"], "", deadline, killed=True)
        checks.append(Check("deadline", False, why))
        print(checks[-1].line())
    elif outcome.kind == "died":
        why = f"the controller ended its process ({exit_text(outcome.exitcode)}) in "
        why += f"{where['now']}; no further check was run"
        checks.append(Check("process", False, why))
        print(checks[-1].line())
    print(summary(checks, len(CHECKS), scope(duration)))
    return 0 if checks and all(c.ok for c in checks) else 1


def summary(checks: list[Any], n_checks: int, scope_text: str = "") -> str:
    """'7/9 checks passed; failed: shape; not checked: step-time', when the checks were
    stopped how many were not run, and what no check covers (`scope_text`)."""
    failed = [c.name for c in checks if not c.ok and not getattr(c, "skipped", False)]
    skipped = [c.name for c in checks if getattr(c, "skipped", False)]
    passed = sum(1 for c in checks if c.ok)
    text = f"{passed}/{n_checks} checks passed"
    text += f"; failed: {', '.join(failed)}" if failed else ""
    text += f"; not checked: {', '.join(skipped)}" if skipped else ""
    if checks and checks[-1].name in STOPS:
        text += f"; {n_checks - len(checks) + 1} not run"
        text += "; --deadline-s sets the deadline" if checks[-1].name == "deadline" else ""
    return text + (f" ({scope_text})" if scope_text else "")


def _check_in_child(
    send: Any, spec_text: str, opt_texts: list[str], duration: float, deadline: float
) -> None:
    """In the child: load and build the controller (a bad SPEC or option raises, the parent
    reports it in one line), then run the checks, sending each as it finishes."""
    from workbench.cli.controller_args import option_texts
    from workbench.sim.contract import Check, Hung, Watch, hung_reason, iter_checks, short_scenario
    from workbench.sim.registry import (
        ControllerSpec,
        controller_entries,
        entry_name,
        make_controller,
        options_from_text,
    )

    watch = Watch(deadline, on_phase=lambda where: send(("phase", where)))
    with warnings.catch_warnings(record=True) as caught:  # deprecated imports of the plug-in
        warnings.simplefilter("always", DeprecationWarning)
        entries = controller_entries([spec_text])
        name = entry_name(spec_text, entries)
        spec = ControllerSpec(name)
        if name in entries:
            texts = option_texts(opt_texts, [name])[name]
            spec = ControllerSpec(name, options_from_text(entries[name], texts))

        def factory() -> Any:
            return make_controller(spec, entries)

        try:
            watch.build(factory)  # a bad name or option: one line, exit 2, before any run
        except Hung as hung:
            send(("check", Check("deadline", False, hung_reason(hung.where, "", deadline))))
            return
    send(("built", ""))
    for w in caught:
        if issubclass(w.category, DeprecationWarning):
            send(("warning", f"warning: {w.filename}, line {w.lineno}: {w.message}"))
    for check in iter_checks(factory, short_scenario(1, duration), watch):
        send(("check", check))
