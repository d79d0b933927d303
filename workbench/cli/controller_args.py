"""The controller flags that `run`, `compare` and `check-controller` share: `--controller` and
`--controller-opt [NAME.][estimator.]KEY=VALUE` (one controller's or one of several)."""

from __future__ import annotations

import argparse

from workbench.errors import UserError, did_you_mean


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
