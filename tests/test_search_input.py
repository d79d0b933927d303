"""Bad `[search]` input: one line naming the key, the value and what is allowed, exit 2,
nothing written."""

from __future__ import annotations

import pytest

from tests.helpers.cli import one_line, run_cli

HEAD = """
title = "bad search"
seeds = 2
[[scenario]]
label = "c1"
base = "paper-case1"
[[controller]]
label = "TDC"
name = "tdc"
"""
TUNE = '[search]\nuse = "tune"\n{extra}\n[search.space.TDC]\n{space}\n'
GAIN = '"scenario.kp.x" = { low = 1.0, high = 40.0 }'
STRESS = '[search]\nuse = "stress"\n{extra}\n[search.space.scenario]\n{space}\n'
DRAG = "drag_scale = { low = 0.5, high = 2.0 }"

CASES = [
    (TUNE.format(extra="use2 = 1", space=GAIN), "[search] use2: unknown key; allowed: use,"),
    ('[search]\nuse = "fit2"\n', "[search] use = 'fit2': allowed tune, stress"),
    (
        TUNE.format(extra="trials = 0", space=GAIN),
        "[search] trials = 0: allowed integers 1..100000",
    ),
    (
        TUNE.format(extra='sampler = "bayes"', space=GAIN),
        "[search] sampler = 'bayes': allowed tpe, cmaes, random, grid",
    ),
    (
        TUNE.format(extra="per_round = 65", space=GAIN),
        "[search] per_round = 65: allowed integers 1..64",
    ),
    (
        TUNE.format(extra="sampler_seed = -1", space=GAIN),
        "[search] sampler_seed = -1: allowed integers 0..4294967295",
    ),
    (
        TUNE.format(extra="heldout_seeds = [1, 5]", space=GAIN),
        "[search] heldout_seeds: seed 1 is also a training seed",
    ),
    (
        TUNE.format(extra='objective = { metric = "speed" }', space=GAIN),
        "[search] objective metric = 'speed': allowed rms_whole, rms_steady, max_err,",
    ),
    (
        TUNE.format(extra='objective = { over_seeds = "quantile", quantile = 1.5 }', space=GAIN),
        "[search] objective quantile = 1.5: allowed a number in [0, 1]",
    ),
    (TUNE.format(extra="bound = 0.5", space=GAIN), '[search] bound: only with use = "stress"'),
    (
        TUNE.format(extra="", space='"scenario.kp.x" = { low = 5.0, high = 1.0 }'),
        "[search.space.TDC] scenario.kp.x low = 5.0, high = 1.0: allowed low < high",
    ),
    (
        TUNE.format(extra="", space='"scenario.kp.x" = { low = 0.0, high = 1.0, log = true }'),
        "[search.space.TDC] scenario.kp.x low = 0.0: a log range needs low > 0",
    ),
    (
        TUNE.format(extra="", space="lam = { low = 0.1, high = 1.0 }"),
        "unknown option 'lam'; allowed: estimator,",
    ),
    (TUNE.format(extra="", space='estimator = ["raw", "nope"]'), "estimator"),
    (
        TUNE.format(extra="", space='"scenario.kp.x" = { low = 1.0, high = 2.0, stepp = 1 }'),
        "[search.space.TDC] scenario.kp.x stepp: unknown key; allowed: low, high, log, int, step",
    ),
    (
        STRESS.format(extra="", space="drag_scale = { low = 0.5, high = 200.0 }"),
        "drag_scale=200.0: allowed range [0, 100]",
    ),
    (
        STRESS.format(extra="", space="seed = { low = 0, high = 5, int = true }"),
        "a run's seed is not a scenario field",
    ),
    (
        STRESS.format(extra="heldout_seeds = 3", space=DRAG),
        '[search] heldout_seeds: only with use = "tune"',
    ),
    (
        '[search]\nuse = "stress"\n[search.space.TDC]\n' + GAIN + "\n",
        "[search.space.TDC]: a stress searches the scenario's fields only",
    ),
    (
        '[search]\nuse = "tune"\n[search.space.MPC]\n' + GAIN + "\n",
        "[search.space.MPC]: not a controller label; labels: TDC",
    ),
]


@pytest.mark.parametrize(("search", "expected"), CASES, ids=[str(i) for i in range(len(CASES))])
def test_bad_search_input_is_one_line_naming_the_field(tmp_path, search, expected):
    file = tmp_path / "bad.toml"
    file.write_text(HEAD + search)
    out = tmp_path / "out"
    rc, _, err = run_cli(["study", str(file), "--out", str(out)])
    assert rc == 2
    line = one_line(err)
    assert line.startswith("error: bad.toml: "), line
    assert expected in line, line
    assert not out.exists()
