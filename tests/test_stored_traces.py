"""Stored traces read back exactly, are written without deflating (the bookkeeping of every
traced run), and a trace deflated by older code reads the same."""

from __future__ import annotations

import zlib

import numpy as np

from workbench.study.store import traces


def _trace(n: int = 51) -> dict:
    rng = np.random.default_rng(3)
    per_axis = lambda: np.round(rng.normal(size=(n, 3)), 4)  # noqa: E731
    return {
        "t": np.round(np.arange(n) * 0.1, 4),
        "eta": per_axis(), "eta_r": np.zeros((n, 3)), "nu": per_axis(),
        "eta_hat": per_axis(), "tau": per_axis(),
        "step_us_percentiles": [1.5, 2.0, 3.25],
        "status": "ok", "fail_time": None,
    }  # fmt: skip


def test_a_stored_trace_reads_back_bit_for_bit_and_is_not_deflated() -> None:
    trace = _trace()
    row = traces.trace_row("r0", trace)
    back = traces.trace_from_row(row)
    for name in traces.ARRAYS:
        want = np.asarray(trace[name], float)
        assert back[name].tobytes() == want.tobytes(), name
    # eta_r is all zeros: a deflating level would shrink it to a few bytes
    blob = dict(zip(traces.COLUMNS, row, strict=True))["eta_r"]
    assert len(blob) >= 51 * 3 * 8
    nu = traces.velocity_row("r0", trace)[1]
    assert traces.velocity_from_blob(nu).tobytes() == trace["nu"].tobytes()


def test_a_trace_deflated_by_older_code_reads_the_same() -> None:
    trace = _trace()
    row = list(traces.trace_row("r0", trace))
    deflated = list(row)
    for i, name in enumerate(traces.COLUMNS):
        if name in traces.ARRAYS:
            raw = zlib.decompress(row[i])
            deflated[i] = zlib.compress(raw, 1)
    new, old = traces.trace_from_row(tuple(row)), traces.trace_from_row(tuple(deflated))
    for name in traces.ARRAYS:
        assert new[name].tobytes() == old[name].tobytes(), name


def test_a_batch_downsampled_at_once_is_each_trace_downsampled_alone() -> None:
    """`downsample_traces` (a batch's small traces in one pass per array) gives every value of
    `downsample_trace` on each trace: seeds that ran to the end, seeds that diverged at
    different steps (other lengths), and a trace of a serial run beside them."""
    from tests.helpers.batch_cases import drifting, short
    from workbench.sim.batch import run_batch
    from workbench.sim.registry import ControllerSpec, make_controller
    from workbench.sim.runner import run
    from workbench.study.results import downsample_trace, downsample_traces

    spec = ControllerSpec("tdc", {})
    batch = run_batch(drifting(0.3), lambda: make_controller(spec), list(range(8)))
    assert len({len(tr.t) for tr in batch}) > 2  # some seeds stopped early, at other steps
    serial = run(short("paper-case1", duration=2.0), make_controller(spec), seed=3)
    given = [*batch, serial]
    together = downsample_traces(given)
    for tr, got in zip(given, together, strict=True):
        want = downsample_trace(tr)
        assert list(got) == list(want)
        for name, value in want.items():
            if isinstance(value, np.ndarray):
                assert got[name].dtype == value.dtype and got[name].shape == value.shape, name
                assert got[name].tobytes() == value.tobytes(), name
            else:
                assert got[name] == value, name
