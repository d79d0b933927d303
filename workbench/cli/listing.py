"""`python -m workbench list`: the built-in scenarios, vehicles, controllers and estimators
(with `--verbose`, each one's options and whether it has a batch version)."""

from __future__ import annotations

import argparse

from workbench.sim.scenario import builtin_scenarios


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--controller", action="append", default=[], help="also load path/to/file.py:ClassName"
    )
    parser.add_argument(
        "--verbose",
        action="store_true",
        help="show each controller's and estimator's options and which have a batch version",
    )


def execute(args: argparse.Namespace) -> int:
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
