"""`python -m workbench compare`: run every experiment and write the report.

Flow: options (CLI > --config TOML > defaults, checked once by workbench.study.settings) ->
the paper study and the beyond study (workbench.study.catalog) -> the one engine entry point
(workbench.study.engine.run_engine, shared with `study` and the Python API: the output
directory's lock and owner check, unique runs, cached rows reused with --resume, the rest on the
executor, then the serial timing pass in this process, the only source of compute times) ->
data/ -> the report (workbench.report.html).
The default output is reports/ only for the paper's full compare (the committed report); any
other compare (--quick, other seeds, --only, extra controllers) writes reports-scratch/ unless
--out says otherwise. The previous report stays untouched until every run is done.

Compare config (TOML, parsed by workbench.study.compare_config with tomllib: never executes code):
    seeds = 20                    # Monte Carlo seeds 0..seeds-1, 1..100000
    jobs = 2                      # local worker processes
    quick = false                 # short runs, 2 seeds unless `seeds` is given
    step_budget_ms = 50.0         # a controller step slower than this fails the run
    extra_controllers = ["my_ctrl.py:MyController", "kf_tde"]   # like repeated --controller
    [controllers.enkf_tde]        # options for any controller, checked by the controller
    enkf_implementation = "reference"
Options under [controllers.NAME] apply to every run of NAME; an experiment's own varied option
(e.g. Table 3's n_ensemble) wins over them, and the report lists the options in force.
Loading a controller *file* (`path.py:Class`) executes that file: only load files you trust.
"""

from __future__ import annotations

import argparse
import dataclasses
import importlib
import sys
import time
from typing import Any

from workbench.cli.controller_args import add_controller_arguments, option_texts
from workbench.cli.run_flags import (
    add_run_arguments,
    interrupted_message,
    notify,
    print_per_seed,
    progress_bar,
    settings_from_args,
)
from workbench.errors import UserError, did_you_mean
from workbench.sim.registry import (
    ControllerSpec,
    controller_entries,
    entry_name,
    make_controller,
    merge_options,
    option_error,
    options_from_text,
)
from workbench.study.assumptions import assumptions
from workbench.study.catalog import compare_studies
from workbench.study.compare_config import (
    SEEDS_MAX,
    CompareConfig,
    check_controller_names,
    load_compare_config,
)
from workbench.study.engine import Job, RunsInterrupted, all_failed, run_engine
from workbench.study.experiments import Plan
from workbench.study.outdir import Owner
from workbench.study.settings import RunSettings, check_int

QUICK_SEEDS = 2
CANONICAL_SEEDS = 20  # the committed report's
CANONICAL_OUT = "reports"
SCRATCH_OUT = "reports-scratch"


def configure(parser: argparse.ArgumentParser) -> None:
    parser.description = (
        "Run the paper's experiments and write OUT/index.html. A controller given as "
        "path/to/file.py:ClassName is imported, which executes that file: only load files you "
        "trust. A --config TOML is only read (tomllib), never executed."
    )
    add_run_arguments(
        parser,
        out_help=f"report directory (default {CANONICAL_OUT}/ for the paper's full compare, "
        f"{SCRATCH_OUT}/ for any other: --quick, --seeds other than {CANONICAL_SEEDS}, --only, "
        "extra controllers, a config)",
    )
    parser.add_argument(
        "--beyond-seeds",
        type=int,
        default=5,
        help="seeds of the beyond-the-paper grids, at most --seeds (default 5: ~2600 runs "
        "at 20 seeds would take 40 min on 2 cores)",
    )
    parser.add_argument("--config", default=None, help="compare config TOML (see module doc)")
    parser.add_argument("--only", default=None, help="comma-separated experiment names")
    add_controller_arguments(parser, multiple=True)


# --- options --------------------------------------------------------------------------------------


def load_config(path: str | None) -> CompareConfig:
    """The --config file (workbench.study.compare_config: tomllib only), or an empty config."""
    return CompareConfig() if path is None else load_compare_config(path)


def is_canonical(args: argparse.Namespace, config: CompareConfig) -> bool:
    """The paper's full compare, as committed in reports/: the only run written there by
    default, so a quick look never replaces the committed report."""
    seeds = args.seeds if args.seeds is not None else config.seeds
    quick = args.quick if args.quick is not None else config.quick
    return (
        not quick
        and seeds in (None, CANONICAL_SEEDS)
        and args.beyond_seeds == 5
        and args.only is None
        and args.config is None
        and not args.controller
        and not args.controller_opt
        and not args.mpc_backend
    )


def _settings(args: argparse.Namespace, config: CompareConfig) -> tuple[RunSettings, int]:
    """Command line > config file > defaults; returns the settings and the beyond seeds."""
    out = args.out
    if out is None:
        out = CANONICAL_OUT if is_canonical(args, config) else SCRATCH_OUT
    defaults = {
        "seeds": config.seeds,
        "quick": config.quick,
        "jobs": config.jobs,
        "step_budget_ms": config.step_budget_ms,
        "run_deadline_s": config.run_deadline_s,
    }
    settings = settings_from_args(args, out=out, seeds_max=SEEDS_MAX, defaults=defaults)
    if settings.seeds is None:
        seeds = QUICK_SEEDS if settings.quick else CANONICAL_SEEDS
        settings = dataclasses.replace(settings, seeds=seeds)
    beyond = check_int("--beyond-seeds", args.beyond_seeds, 1, SEEDS_MAX)
    return settings, min(beyond, settings.seeds or CANONICAL_SEEDS)


def _mpc_unavailable(entries: dict[str, Any]) -> str:
    if "mpc" not in entries:
        return "no controller named mpc is registered"
    if not entries["mpc"].source.startswith("built-in"):
        return ""
    try:
        importlib.import_module("controllers.mpc")
    except ImportError as exc:  # a solver missing on this platform: shown in the report's cells
        return f"controllers.mpc cannot be imported: {type(exc).__name__}: {exc}"
    return ""


def build_plan(args: argparse.Namespace, config: CompareConfig, settings: RunSettings, beyond: int):
    """The plan, the registry entries and the extra controller sources."""
    sources = list(config.controller_sources) + list(args.controller)
    entries = controller_entries(sources)
    check_controller_names(config, entries, f"compare config {args.config!r}")
    cfg_opts = {k: dict(v) for k, v in config.controller_options.items()}
    mpc_reason = _mpc_unavailable(entries)
    if args.mpc_backend:
        cfg_opts.setdefault("mpc", {})["backend"] = args.mpc_backend
    for name, opts in cfg_opts.items():  # checked even if no selected experiment uses them
        if name != "mpc" or not mpc_reason:
            where = f"config controllers.{name}"
            if name == "mpc" and args.mpc_backend:
                where = f"--mpc-backend={args.mpc_backend!r}"
            _check_options(ControllerSpec(name, opts), entries, where)
    names = []
    n_config = len(config.controller_sources)
    for i, text in enumerate(sources):
        name = entry_name(text, entries)
        if name not in entries:
            what = (
                f"compare config {args.config!r}: extra_controllers[{i}]={text!r}"
                if i < n_config
                else f"--controller={text!r}"
            )
            raise UserError(
                f"{what}: unknown controller; available: "
                f"{', '.join(sorted(entries))} (or give path/to/file.py:ClassName)"
                + did_you_mean(text, entries)
            )
        names.append(name)
    cli_opts = option_texts(args.controller_opt, list(dict.fromkeys(names)))
    extra = []
    for name in names:
        typed = options_from_text(entries[name], cli_opts[name], cfg_opts.get(name))
        spec = ControllerSpec(name, merge_options(cfg_opts.get(name, {}), typed), name)
        if spec.key() not in {s.key() for s in extra}:
            extra.append(spec)
    plan = Plan(
        seeds=tuple(range(settings.seeds or CANONICAL_SEEDS)),
        beyond_seeds=beyond,
        quick=settings.quick,
        extra=tuple(extra),
        options=cfg_opts,
        mpc_unavailable=mpc_reason,
    )
    file_sources = tuple(s for s in sources if ":" in s and s.split(":", 1)[0].endswith(".py"))
    return plan, entries, file_sources


def drop_duplicate_extras(studies: list, plan: Plan, entries: dict[str, Any]) -> list:
    """An extra controller (`--controller`) that is, with its options in force, the same as a
    built-in cell of an experiment (e.g. `--controller enkf_tde` = EnKF-TDE (N=100)) adds no
    second row: specs are compared by validated options, not by the text that named them."""
    extra_keys = {s.key() for s in plan.extra}
    cache: dict[str, Any] = {}

    def in_force(spec: ControllerSpec) -> Any:
        if spec.key() not in cache:
            try:
                ctrl = make_controller(spec, entries)
                opts = getattr(ctrl, "options", None)
                is_dc = opts is not None and dataclasses.is_dataclass(opts)
                cache[spec.key()] = dataclasses.asdict(opts) if is_dc else None
            except Exception:  # noqa: BLE001 - a broken constructor is reported per run
                cache[spec.key()] = None
        return cache[spec.key()]

    def duplicate(cell: Any, builtin: list) -> bool:
        mine = in_force(cell.spec)
        return mine is not None and any(
            b.spec.name == cell.spec.name
            and b.scenario.digest() == cell.scenario.digest()
            and in_force(b.spec) == mine
            for b in builtin
        )

    out = []
    for study in studies:
        exps = []
        for exp in study.experiments:
            builtin = [c for c in exp.cells if c.spec.key() not in extra_keys]
            cells = tuple(
                c for c in exp.cells if c.spec.key() not in extra_keys or not duplicate(c, builtin)
            )
            exps.append(
                exp if len(cells) == len(exp.cells) else dataclasses.replace(exp, cells=cells)
            )
        out.append(dataclasses.replace(study, experiments=tuple(exps)))
    return out


def _check_options(spec: ControllerSpec, entries: dict[str, Any], where: str) -> None:
    """A bad option is a one-line user error before any run."""
    error = option_error(spec, entries)
    if error is not None:
        raise UserError(f"{where}: {error}")


# --- execute --------------------------------------------------------------------------------------


def execute(args: argparse.Namespace) -> int:
    from workbench.report.html import render_report

    start = time.perf_counter()
    config = load_config(args.config)
    settings, beyond = _settings(args, config)
    plan, entries, file_sources = build_plan(args, config, settings, beyond)
    studies = compare_studies(plan)
    if args.only is not None:
        studies = _only(studies, args.only)
    studies = drop_duplicate_extras(studies, plan, entries)
    job = Job(studies, plan, entries, Owner("compare"), file_sources)
    try:
        studies, outcome = run_engine(
            job,
            settings,
            progress=progress_bar("compare"),
            notify=notify,
            extra=lambda outcome: {
                "assumptions": assumptions(plan, outcome.in_force),
                "settings": {
                    "beyond_seeds": beyond,
                    "only": args.only,
                    "extra_controllers": [s.display for s in plan.extra],
                },
            },
            render=render_report,
        )
    except RunsInterrupted as exc:
        print(interrupted_message(exc, settings.out / "data"), file=sys.stderr)
        return 1
    statuses = outcome.rows.column("status")
    n_failed, n_div = statuses.count("failed"), statuses.count("diverged")
    print(
        f"compare: {len(outcome.tasks)} runs ({outcome.reused} reused, {n_failed} failed, "
        f"{n_div} diverged) in {time.perf_counter() - start:.1f} s (timing pass "
        f"{outcome.timing_s:.1f} s) -> {settings.out / 'index.html'}"
    )
    print_per_seed(outcome.per_seed)
    dead = all_failed(outcome)
    if dead:
        print(f"error: every run of {', '.join(dead)} failed (see the report)", file=sys.stderr)
        return 1
    return 0


def _only(studies: list, text: str) -> list:
    """`--only a,b`: at least one name, every one known (nothing is written otherwise)."""
    wanted = [w.strip() for w in text.split(",") if w.strip()]
    names = [e.name for s in studies for e in s.experiments]
    if not wanted:
        raise UserError(f"--only={text!r}: no experiment named; available: {', '.join(names)}")
    for w in wanted:
        if w not in names:
            raise UserError(
                f"--only={w!r}: unknown experiment; available: {', '.join(names)}"
                + did_you_mean(w, names)
            )
    selected = [s.only(set(wanted)) for s in studies]
    return [s for s in selected if s.experiments]
