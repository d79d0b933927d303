"""Shared test settings.

Hypothesis profiles: `ci` (the default, used by `make test` and `.ci/run`) derandomizes every
property test and keeps no example database, so the suite draws the same examples on every
machine and every run; `explore` (`make test-explore`) draws new random examples each time, to
look for new failures by hand. Pick one with `--hypothesis-profile NAME`.
"""

from __future__ import annotations

from hypothesis import HealthCheck, settings

settings.register_profile(
    "ci",
    derandomize=True,
    database=None,
    deadline=None,
    print_blob=True,
    suppress_health_check=[HealthCheck.too_slow],
)
settings.register_profile(
    "explore",
    derandomize=False,
    deadline=None,
    max_examples=200,
    suppress_health_check=[HealthCheck.too_slow],
)
settings.load_profile("ci")
