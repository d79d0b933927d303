"""Golden traces: short recorded runs that the closed loops must reproduce.

`tests/test_golden_traces.py` runs every entry of `RUNS` through the per-seed runner (and, for a
law with a batch version, through `run_batch`) and compares the trace with the one stored here:
position, velocity, command and estimate arrays to 1e-12 (absolute and relative), the
measurement as velocity + the seed's own measurement noise, and the run's status, reason, stop
step and counters exactly. One file per law, `<file>.npz`, holds its runs; `machine.json` says on
which machine (CPU, Python, numpy) they were recorded.

    PYTHONPATH=. python tests/golden/record.py           # re-record every file and machine.json
    PYTHONPATH=. python tests/golden/record.py --check   # record nothing; say which runs are
                                                         # bit for bit on this machine

Re-record only when a number is meant to change, and say so in the commit: the goldens pin the
numbers of today's loop, so a refactor of the loop is checked against them.
"""

from __future__ import annotations

import argparse
import json
import platform
import re
import sys
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

HERE = Path(__file__).resolve().parent
FAULTY = HERE.parent / "helpers" / "faulty_controllers.py"
STORED = ("eta", "nu", "tau", "eta_hat", "v_hat")  # z is checked as nu + measurement noise
META = ("status", "reason", "fail_step", "fail_time", "decision_period", "tau_limit")
TOL = 1e-12  # absolute and relative
DURATION = 0.6  # s: 60 control steps at the paper's T

# name -> (built-in scenario, changes); every run is DURATION long unless its changes say so
CASES: dict[str, tuple[str, dict[str, Any]]] = {
    "case1": ("paper-case1", {}),
    "case2": ("paper-case2", {}),
    "case3": ("paper-case3", {}),
    "velocity": ("paper-case1", {"process_noise": "velocity"}),
    "current": (
        "paper-case2",
        {"current": (0.2, -0.1, 0.05), "current_tau": 5.0, "current_sigma": 0.05},
    ),
    "force-saturated": ("paper-case3", {"process_noise": "force", "tau_max": 40.0}),
    "heading-coarse-mismatch": (
        "paper-case2",
        {"psi_c": 0.4, "T": 0.05, "duration": 2.0, "drag_scale": 1.5, "added_mass_scale": 0.8},
    ),
    "noise-free": ("noise-free", {}),
    "heading-current": (
        "paper-case1",
        {
            "psi_c": -0.3,
            "process_noise": "force",
            "current": (0.1, 0.2, 0.0),
            "current_tau": 2.0,
            "current_sigma": 0.1,
        },
    ),
}
# every noise case with every process-noise mode, short (the modes' pairings not covered above)
MODES = {
    f"{base}-{mode}": (base, {"process_noise": mode, "duration": 0.4})
    for base in ("paper-case1", "paper-case2", "paper-case3", "noise-free")
    for mode in ("velocity", "force")
    if (base, mode) != ("paper-case1", "velocity")
}
CASES.update(MODES)


class IntCommand:
    """Returns an int array (not the runner's inline float path): the full check converts it."""

    name = "int_command"

    def reset(self, ctx) -> None:
        self.k = 0

    def step(self, obs):
        return np.array([int(obs.k % 7) - 3, 2, -1])


@dataclass(frozen=True)
class GoldenRun:
    """One recorded run, stored as `<name>/<array>` in `<file>.npz` (one file per law)."""

    file: str
    name: str
    case: str  # a key of CASES
    law: str  # a registered controller, or a class of tests/helpers/faulty_controllers.py
    options: dict[str, Any] = field(default_factory=dict)
    seed: int = 4
    faulty: bool = False  # `law` names a class in tests/helpers/faulty_controllers.py

    def scenario(self):
        from workbench.sim.scenario import builtin_scenario

        base, changes = CASES[self.case]
        changes = {"duration": DURATION, **changes}
        return builtin_scenario(base).with_(steady_start=changes["duration"] / 2, **changes)

    def factory(self) -> Callable[[], Any]:
        """Builds a fresh controller (one per run)."""
        from workbench.sim.registry import ControllerSpec, controller_entries, make_controller

        if self.law == "IntCommand":
            return IntCommand
        if self.faulty:
            entries = controller_entries([f"{FAULTY}:{self.law}"])
            (name,) = (n for n, e in entries.items() if e.origin.endswith(f":{self.law}"))
            return lambda: make_controller(ControllerSpec(name), entries)
        spec = ControllerSpec(self.law, dict(self.options))
        return lambda: make_controller(spec)


NOISE = ("case1", "case2", "case3", "velocity", "current")
LAWS: dict[str, tuple[str, dict[str, Any]]] = {
    "linear": ("linear", {}),
    "tdc": ("tdc", {}),
    "enkf_tde": ("enkf_tde", {}),
    "kf_tde": ("kf_tde", {}),
    "mpc": ("mpc", {}),
    "tdc_enkf_classic": ("tdc", {"estimator": "enkf_classic"}),
}
LOOP_CASES = ("force-saturated", "heading-coarse-mismatch")
FAULTS = ("RaiseAtStep", "NaNAtStep", "WrongShape")
RUNS: list[GoldenRun] = [
    *(GoldenRun(f, case, case, *LAWS[f]) for f in LAWS for case in NOISE),
    *(GoldenRun(f, case, case, *LAWS[f]) for f in ("tdc", "enkf_tde") for case in LOOP_CASES),
    GoldenRun("enkf_tde", "case1-oracle", "case1", "enkf_tde", {"forecast": "oracle"}),
    GoldenRun("tdc", "diverging", "case1", "tdc", {"reading": "literal"}, seed=0),  # at step 4
    GoldenRun("tdc", "noise-free", "noise-free", "tdc", seed=0),
    *(GoldenRun("tdc", case, case, "tdc") for case in MODES),
    GoldenRun("tdc", "heading-current", "heading-current", "tdc"),
    GoldenRun("linear", "heading-current", "heading-current", "linear"),
    *(GoldenRun("faults", law, "case1", law, seed=2, faulty=True) for law in FAULTS),
    GoldenRun("faults", "IntCommand", "case1", "IntCommand", seed=2),
]


def record_one(r: GoldenRun, trace) -> dict[str, np.ndarray]:
    """The stored arrays of one run, keyed '<run>/<array>', and its meta as JSON text."""
    key = r.name
    out = {f"{key}/{name}": np.asarray(getattr(trace, name)) for name in STORED}
    meta = {m: getattr(trace, m) for m in META}
    meta["info"] = {k: v for k, v in trace.info.items() if "time" not in k}
    meta["n_steps_timed"] = len(trace.compute_ns)
    out[f"{key}/meta"] = np.array(json.dumps(meta, sort_keys=True))
    return out


def load(file: str) -> dict[str, np.ndarray]:
    with np.load(HERE / f"{file}.npz", allow_pickle=False) as data:
        return {k: data[k] for k in data.files}


def golden_of(r: GoldenRun, stored: dict[str, np.ndarray]) -> tuple[dict[str, np.ndarray], dict]:
    key = r.name
    arrays = {name: stored[f"{key}/{name}"] for name in STORED}
    return arrays, json.loads(str(stored[f"{key}/meta"]))


def measurement_noise(r: GoldenRun, n: int) -> np.ndarray:
    """The run's measurement noise as documented: N(0, R) from its own stream, one block."""
    from workbench.sim.streams import streams

    sc = r.scenario()
    draws = streams(r.seed)["measurement"].standard_normal((sc.n_steps, 3))
    return (draws * np.sqrt(sc.noise.r_array))[:n]


def differences(r: GoldenRun, trace, stored: dict[str, np.ndarray]) -> list[str]:
    """What differs from the golden beyond TOL (empty: the same run)."""
    arrays, meta = golden_of(r, stored)
    out = []
    want_z = arrays["nu"][:-1] + measurement_noise(r, len(arrays["tau"]))
    for name, want in (*arrays.items(), ("z", want_z)):
        got = np.asarray(getattr(trace, name))
        if got.shape != want.shape:
            out.append(f"{name}: shape {got.shape}, golden {want.shape}")
        elif not np.allclose(got, want, rtol=TOL, atol=TOL, equal_nan=True):
            out.append(f"{name}: max |diff| {np.nanmax(np.abs(got - want)):.3g}")
    got_meta = json.loads(str(record_one(r, trace)[f"{r.name}/meta"]))
    if trace.batched:  # a batched trace has no step times; the rest is the per-seed run's
        got_meta["n_steps_timed"] = meta["n_steps_timed"]
    for k in sorted(set(meta) | set(got_meta)):
        if _comparable(k, meta.get(k)) != _comparable(k, got_meta.get(k)):
            out.append(f"{k}: {got_meta.get(k)!r}, golden {meta.get(k)!r}")
    return out


def _comparable(key: str, value: Any) -> Any:
    """A failure's reason without the line number in the controller file it names: the test
    helpers' files change, the run does not."""
    if key == "reason" and isinstance(value, str):
        return re.sub(r", line \d+\)", ", line N)", value)
    return value


def bit_for_bit(r: GoldenRun, trace, stored: dict[str, np.ndarray]) -> bool:
    arrays, _ = golden_of(r, stored)
    same = all(
        np.array_equal(np.asarray(getattr(trace, n)), a, equal_nan=True) for n, a in arrays.items()
    )
    want_z = arrays["nu"][:-1] + measurement_noise(r, len(arrays["tau"]))
    return same and np.array_equal(trace.z, want_z, equal_nan=True)


def machine() -> dict[str, str]:
    """What decides the last bits of a float result: CPU, OS, Python, numpy, numba."""
    import numba

    cpu = platform.processor()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return {
        "cpu": cpu or "unknown",
        "machine": platform.machine(),
        "system": platform.platform(),
        "python": platform.python_version(),
        "numpy": np.__version__,
        "numba": numba.__version__,
    }


def run_serial(r: GoldenRun):
    from workbench.sim.runner import run

    return run(r.scenario(), r.factory()(), seed=r.seed)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--check", action="store_true", help="compare only, write nothing")
    args = parser.parse_args(argv)
    if args.check:
        return check()
    files: dict[str, dict[str, np.ndarray]] = {}
    for r in RUNS:
        files.setdefault(r.file, {}).update(record_one(r, run_serial(r)))
    for name, arrays in files.items():
        np.savez_compressed(HERE / f"{name}.npz", **arrays)
    (HERE / "machine.json").write_text(json.dumps(machine(), indent=2) + "\n")
    total = sum((HERE / f"{n}.npz").stat().st_size for n in files)
    print(f"recorded {len(RUNS)} runs in {len(files)} files, {total / 1024:.0f} KB")
    return 0


def check() -> int:
    """Each run per seed and, where the law has a batch version, batched: bit for bit or not."""
    from workbench.sim.batch import run_batch, supports_batch

    worst = 0
    for r in RUNS:
        stored = load(r.file)
        loops = [("per seed", run_serial(r))]
        if supports_batch(r.factory()()):
            loops.append(("batched", run_batch(r.scenario(), r.factory(), [r.seed, r.seed + 1])[0]))
        for loop, trace in loops:
            diff = differences(r, trace, stored)
            same = bit_for_bit(r, trace, stored)
            worst = max(worst, 2 if diff else 0 if same else 1)
            verdict = "; ".join(diff) if diff else "bit for bit" if same else "within 1e-12"
            print(f"{r.file}/{r.name} ({loop}): {verdict}")
    print("recorded on", json.loads((HERE / "machine.json").read_text()))
    print("this machine", machine())
    return 1 if worst == 2 else 0


if __name__ == "__main__":
    sys.exit(main())
