"""Running a controller in a child process that can be killed: the only stop that works when a
controller is stuck where no signal reaches it (inside compiled code), or ends its own process.

`call_in_child(target, args, kill_after_s, on_message)` spawns a process that runs
`target(send, *args)`; `send(message)` passes a picklable message to `on_message` in this
process while the child runs, and the child's return value (or the exception it raised) comes
back as the `Outcome`. A child that ends without an answer is `died` (with its exit code); one
still running after `kill_after_s` is killed (`killed`). The child ignores SIGINT (this process
handles Ctrl-C, then kills it) and dies with this process (`die_with_parent`), so a killed tool
leaves nothing computing. Pool workers (workbench.study.executor) use the same two rules.
"""

from __future__ import annotations

import ast
import ctypes
import multiprocessing
import os
import signal
import sys
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from workbench.errors import UserError
from workbench.sim import interrupts

PR_SET_PDEATHSIG = 1  # linux/prctl.h
POLL_S = 0.5  # how often the parent looks at the clock while the child is silent


def deadline_grace(deadline_s: float) -> float:
    """How long past its deadline a controller may take before its process is killed: its own
    timer (SIGALRM) should have stopped it by then, and a spawned process must import first."""
    return 5.0 + 0.05 * deadline_s


def die_with_parent(parent: int) -> None:
    """End this process when `parent` ends (PR_SET_PDEATHSIG on Linux, else a watching thread)."""
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        ok = sys.platform.startswith("linux") and libc.prctl(PR_SET_PDEATHSIG, signal.SIGKILL) == 0
    except (OSError, AttributeError):
        ok = False
    if not ok:
        threading.Thread(target=_watch_parent, args=(parent,), daemon=True).start()
    if os.getppid() != parent:  # the parent died before prctl took effect
        os._exit(1)


def stdout_to_stderr() -> None:
    """In a child or worker process: whatever user code prints (print, or a C library writing to
    descriptor 1) goes to stderr. Such a process answers through a pipe, never on stdout, so
    the tool's stdout (`run --json`, one line per check) stays the tool's own."""
    try:
        sys.stdout.flush()
        os.dup2(sys.stderr.fileno(), 1)
    except (OSError, ValueError, AttributeError):  # no usable descriptors: Python level only
        pass
    sys.stdout = sys.stderr


def check_main_guard(what: str) -> None:
    """Refuse to start spawned processes from an unguarded call at the top level of a script.

    A spawned process imports the main script again (as `__mp_main__`), so a call such as
    `run_study(..., jobs=2)` at the script's top level would run again in every worker, which
    fails there. The main module is re-run unless it is a package's `__main__` (python -m
    workbench, pytest) or interactive; then the module-level statement that made this call
    must be `if __name__ == "__main__":`."""
    where = unguarded_main_call()
    if where is not None:
        raise UserError(
            f"{what}: called at the top level of the script {where} without "
            '`if __name__ == "__main__":`; worker processes import the script again, so put '
            "the call under that guard"
        )


def unguarded_main_call() -> str | None:
    """'path, line N' of the main script's top-level statement that leads to this call, when a
    spawned process would re-run it (not under the __main__ guard), else None."""
    main = sys.modules.get("__main__")
    name = getattr(getattr(main, "__spec__", None), "name", None)
    if name is not None and (name == "__main__" or name.endswith(".__main__")):
        return None  # multiprocessing does not re-run a package's __main__
    path = getattr(main, "__file__", None)
    if main is None or not path:
        return None  # interactive, or a notebook
    frame = sys._getframe(1)
    while frame is not None and not (
        frame.f_globals is vars(main) and frame.f_code.co_name == "<module>"
    ):
        frame = frame.f_back
    if frame is None:
        return None
    line = frame.f_lineno
    try:
        tree = ast.parse(Path(path).read_text(encoding="utf-8"))
    except (OSError, SyntaxError, ValueError):
        return None
    for node in tree.body:
        if node.lineno <= line <= (node.end_lineno or node.lineno):
            return None if _is_main_guard(node) else f"{path}, line {line}"
    return None


def _is_main_guard(node: ast.stmt) -> bool:
    """`if __name__ == "__main__":` (either order of the comparison)."""
    if not isinstance(node, ast.If) or not isinstance(node.test, ast.Compare):
        return False
    test = node.test
    if len(test.ops) != 1 or not isinstance(test.ops[0], ast.Eq):
        return False
    sides = [test.left, test.comparators[0]]
    names = [s.id for s in sides if isinstance(s, ast.Name)]
    texts = [s.value for s in sides if isinstance(s, ast.Constant)]
    return names == ["__name__"] and texts == ["__main__"]


def _watch_parent(parent: int) -> None:
    while os.getppid() == parent:
        time.sleep(1.0)
    os._exit(1)


def exit_text(exitcode: int | None) -> str:
    """A process's end in words: 'exit code 3', 'killed by SIGKILL'."""
    if exitcode is None:
        return "exit code unknown"
    if exitcode < 0:
        try:
            return f"killed by {signal.Signals(-exitcode).name}"
        except ValueError:
            return f"killed by signal {-exitcode}"
    return f"exit code {exitcode}"


@dataclass(frozen=True)
class Outcome:
    """How the child ended: `result` (value), `died` (exitcode) or `killed` (past the limit)."""

    kind: str
    value: Any = None
    exitcode: int | None = None


def call_in_child(
    target: Callable[..., Any],
    args: tuple[Any, ...],
    kill_after_s: float,
    on_message: Callable[[Any], None],
) -> Outcome:
    """Run `target(send, *args)` in a spawned child (module doc). An exception the child
    raised is raised here; so is a KeyboardInterrupt of this process (the child is killed)."""
    ctx = multiprocessing.get_context("spawn")
    reader, writer = ctx.Pipe(duplex=False)
    # not a daemon: a controller may start processes of its own (it is killed here, and dies
    # with this process, either way)
    proc = ctx.Process(target=_child_main, args=(os.getpid(), writer, target, args))
    proc.start()
    writer.close()  # the child holds the only writer: its end is the reader's EOF
    kill_at = time.monotonic() + kill_after_s
    answered = False  # else (killed, Ctrl-C, an error here) the child is killed at once
    try:
        while True:
            left = kill_at - time.monotonic()
            if left <= 0:
                return Outcome("killed")
            if not reader.poll(min(left, POLL_S)):
                continue
            try:
                kind, payload = reader.recv()
            except (EOFError, OSError):  # the child ended without an answer
                answered = True
                proc.join(timeout=10)
                return Outcome("died", exitcode=proc.exitcode)
            if kind == "message":
                on_message(payload)
                continue
            answered = True
            if kind == "raise":
                raise payload
            return Outcome("result", payload)
    finally:
        reader.close()
        _end(proc, grace_s=5.0 if answered else 0.0)


def _end(proc: Any, grace_s: float) -> None:
    """Let the child exit within `grace_s`, then kill it: it is not a daemon, so the
    interpreter's exit would otherwise wait for it forever."""
    proc.join(timeout=grace_s)
    if proc.is_alive():
        proc.kill()
        proc.join(timeout=10)


def _child_main(parent: int, conn: Any, target: Callable[..., Any], args: tuple) -> None:
    interrupts.install(ignore=True)  # here every KeyboardInterrupt is the controller's
    die_with_parent(parent)
    stdout_to_stderr()

    def send(message: Any) -> None:
        conn.send(("message", message))

    try:
        value = target(send, *args)
    except BaseException as exc:  # noqa: BLE001 - passed to the parent, which raises it
        _send_exception(conn, exc)
    else:
        conn.send(("result", value))
    finally:
        conn.close()


def _send_exception(conn: Any, exc: BaseException) -> None:
    if not isinstance(exc, Exception):  # a SystemExit raised here must not end the parent
        exc = RuntimeError(f"the child process raised {type(exc).__name__}: {exc}")
    try:
        conn.send(("raise", exc))
    except Exception:  # noqa: BLE001 - an exception that does not pickle: its text
        conn.send(("raise", RuntimeError(f"{type(exc).__name__}: {exc}")))
