"""The random streams of one run (common random numbers).

`SeedSequence(seed)` spawns one independent stream per purpose: plant process noise,
measurement noise, the controller's own draws, the ocean current and the position fix. Two
controllers on one seed see the same realisation bit for bit, whatever they do.
"""

from __future__ import annotations

from collections.abc import Iterator, Mapping

import numpy as np

# a new stream goes last: SeedSequence children are numbered, so the others keep their draws
STREAMS = ("process", "measurement", "controller", "current", "position")


class Streams(Mapping[str, np.random.Generator]):
    """The independent random streams of one run, by purpose, each built when first asked for.

    Stream i is child i of `SeedSequence(seed)` (`SeedSequence(seed).spawn(...)[i]` is
    `SeedSequence(seed, spawn_key=(i,))`), so building it late gives the same draws; a run
    without a current or a position fix never pays for those generators (a batch of many short
    runs spends more on building streams than on some of its steps).
    """

    __slots__ = ("_built", "_seed")

    def __init__(self, seed: int | None) -> None:
        # no seed: fresh entropy, once, shared by every stream (as one parent sequence)
        self._seed = np.random.SeedSequence().entropy if seed is None else seed
        self._built: dict[str, np.random.Generator] = {}

    def __getitem__(self, name: str) -> np.random.Generator:
        rng = self._built.get(name)
        if rng is None:
            if name not in STREAMS:
                raise KeyError(name)
            i = STREAMS.index(name)
            seq = np.random.SeedSequence(self._seed, spawn_key=(i,))
            rng = self._built[name] = np.random.Generator(np.random.PCG64(seq))
        return rng

    def __iter__(self) -> Iterator[str]:
        return iter(STREAMS)

    def __len__(self) -> int:
        return len(STREAMS)


def streams(seed: int | None) -> Streams:
    """The independent random streams of one run, by purpose."""
    return Streams(seed)
