"""`python -m workbench new-controller NAME`: write a skeleton controller file that runs as is.

The skeleton is a complete, working law (PD + time-delay estimation, the paper's eq. 18 in its
acceleration reading) with declared options, so a researcher starts from something that tracks
the paper's reference and edits `step`. See docs/adding-a-controller.md.
"""

from __future__ import annotations

import argparse
import re
import string
from pathlib import Path

from workbench.cli.checks import out_file

MAX_NAME = 64  # a CLI word, a table label, and a file name ./NAME.py

SKELETON = string.Template('''\
"""$cls: a new controller for auv-workbench (written by `python -m workbench new-controller`).

Run it:   python -m workbench run --scenario noise-free --controller $path:$cls
Check it: python -m workbench check-controller $path:$cls   (the contract, before long studies)
Options:  --controller-opt gain_scale=0.5   (checked against ${cls}Options)
Contract: docs/adding-a-controller.md. Loading this file executes it.

As written it is PD + time-delay estimation with the scenario's gains (eq. 18 of the paper):
    a_des  = a_r + Kp e + Kd e_dot,   e = eta_r - eta_hat,  e_dot = v_r - J v_hat
    tau(k) = tau(k-1) + M_RB (J^T a_des - (v_hat(k) - v_hat(k-1)) / T)
Replace the law in `step`; keep the shapes: every vector is (3,) for x, y, z; tau in N.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from controllers.api import ControlContext, DeadReckoning, Observation, make_options, require


@dataclass(frozen=True)
class ${cls}Options:
    """Every option the controller accepts, with its type and default (nothing else passes)."""

    gain_scale: float = 1.0  # multiplies the scenario's Kp and Kd

    def validate(self, owner: str) -> None:
        require(0 < self.gain_scale <= 100, owner, "gain_scale", self.gain_scale, "(0, 100]")


class $cls:
    name = "$name"  # unique: the name in tables, in `list` and in [controllers.$name]
    options_class = ${cls}Options

    def __init__(self, **options: object) -> None:
        self.options = make_options(${cls}Options, options, f"controller {self.name}")
        self.dead_reckoning = DeadReckoning()

    def reset(self, ctx: ControlContext) -> None:
        """Called once per run, before step 0: take what you need from ctx, clear history."""
        self.T, self.m_rb = ctx.T, ctx.m_rb
        self.kp = self.options.gain_scale * np.asarray(ctx.kp, float)
        self.kd = self.options.gain_scale * np.asarray(ctx.kd, float)
        self.J = ctx.rotation()
        self.tau_max = np.asarray(ctx.tau_max, float)
        self.rng = ctx.rng  # draw random numbers only from here (reproducible per seed)
        self.dead_reckoning.reset(ctx)
        self.tau_prev = np.zeros(3)
        self.v_prev = np.zeros(3)
        self.eta_hat = self.v_hat = np.zeros(3)

    def step(self, obs: Observation) -> np.ndarray:
        """One control step: the measurement obs.z and the reference in, tau(k) in N out."""
        v_hat = obs.z  # the raw measured velocity; put a filter here
        eta_hat = self.dead_reckoning.eta_hat  # position is never measured: dead reckoning
        e = obs.eta_r - eta_hat
        e_dot = obs.v_r - self.J @ v_hat
        a_des = obs.a_r + self.kp * e + self.kd * e_dot
        tau = self.tau_prev + self.m_rb * (self.J.T @ a_des - (v_hat - self.v_prev) / self.T)
        tau = np.clip(tau, -self.tau_max, self.tau_max)
        self.eta_hat, self.v_hat = eta_hat, v_hat
        self.dead_reckoning.advance(v_hat)
        self.tau_prev, self.v_prev = tau, v_hat
        return tau

    def estimate(self) -> tuple[np.ndarray, np.ndarray]:
        """Optional: what the controller believes (eta_hat, v_hat), traced beside the truth."""
        return self.eta_hat, self.v_hat

    def info(self) -> dict[str, float]:
        """Optional: per-run numbers that appear in the metrics as info_<key>."""
        return {}
''')


def class_name(name: str) -> str:
    """'my_ctrl' / 'my-ctrl' -> 'MyCtrl'."""
    return "".join(part[:1].upper() + part[1:] for part in re.split(r"[_-]+", name) if part)


def render(name: str, path: str) -> str:
    """The skeleton's text for controller `name`, saved at `path` (shown in its docstring)."""
    return SKELETON.substitute(name=name, cls=class_name(name), path=path)


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("name", help="controller name: letters, digits, _ or -, e.g. my_smc")
    parser.add_argument("--out", default=None, help="file to write (default: ./NAME.py)")
    parser.add_argument("--force", action="store_true", help="overwrite an existing file")


def execute(args: argparse.Namespace) -> int:
    from workbench.errors import UserError
    from workbench.sim.registry import NAME_PATTERN, controller_entries

    name = args.name
    if len(name) > MAX_NAME:
        raise UserError(f"new-controller name={name[:20]}...: allowed 1..{MAX_NAME} characters")
    if not NAME_PATTERN.fullmatch(name):
        raise UserError(
            f"new-controller name={name!r}: allowed letters, digits, _ or -, starting with a letter"
        )
    taken = controller_entries().get(name)
    if taken is not None:
        raise UserError(f"new-controller name={name!r}: already taken by {taken.source}")
    out = Path(args.out) if args.out else Path(f"{name.replace('-', '_')}.py")
    if out.suffix != ".py":
        raise UserError(f"--out={str(out)!r}: must end in .py")
    out_file("--out", str(out))
    if out.exists() and not args.force:
        raise UserError(f"--out={str(out)!r}: file exists; use --force to overwrite")
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(render(name, out.as_posix()))
    print(f"wrote {out} (class {class_name(name)}, name {name!r}); try:")
    print(
        f"  python -m workbench run --scenario noise-free --controller {out.as_posix()}:"
        f"{class_name(name)}"
    )
    print(f"  python -m workbench check-controller {out.as_posix()}:{class_name(name)}")
    return 0
