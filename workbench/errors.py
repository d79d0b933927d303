"""Errors the user can fix, shared by every layer.

Each is shown by the command line as one line naming the field, the value and the allowed
range, with exit status 2 and no traceback (`--debug` shows it). `ControllerError` lives in
`controllers.base` because controllers may import nothing of the workbench.
"""

from __future__ import annotations

from collections.abc import Iterable

from controllers.base import ControllerError


class UserError(Exception):
    """Anything the user can fix: a bad argument, file or option."""


class ScenarioError(UserError, ValueError):
    """A bad scenario field or file; the message names the field, the value and what is allowed."""


USER_ERRORS: tuple[type[Exception], ...] = (UserError, ControllerError)


def did_you_mean(word: object, choices: Iterable[object]) -> str:
    """'; did you mean 'lam'?' when a close match exists (difflib), else ''.

    Appended to the one-line "unknown ...; allowed: ..." messages so a typo names its fix."""
    import difflib

    names = [str(c) for c in choices]
    close = difflib.get_close_matches(str(word), names, n=1, cutoff=0.6)
    return f"; did you mean {close[0]!r}?" if close else ""
