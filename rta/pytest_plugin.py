"""A pytest plugin (entry point ``simplex_drive``): test your own policy behind the monitor.

Fixtures and options:

* ``simplex_shield`` — a factory ``simplex_shield(density=1.5, seed=0, advanced=None,
  horizon_periods=1)`` (k = 1: a black-box proposal needs no bound; docs/evaluation.md) returning a reset
  :class:`rta.highway.SimplexShield` around the Table II scenario with ORCA-Drive as the baseline;
* ``rta_examples`` — the number of examples asked for with ``--rta-examples N`` (default 5),
  for ``hypothesis.settings(max_examples=...)`` or a plain loop over seeds.
"""

from __future__ import annotations

from typing import Any

import pytest


def pytest_addoption(parser: Any) -> None:
    group = parser.getgroup("simplex-drive")
    group.addoption("--rta-examples", type=int, default=5, help="examples (scenarios) per simplex-drive safety test")


@pytest.fixture
def rta_examples(request: Any) -> int:
    """The number of examples (scenarios) asked for with ``--rta-examples N`` (default 5): for
    ``hypothesis.settings(max_examples=...)`` or a loop over seeds."""
    n = int(request.config.getoption("--rta-examples"))
    if n < 1:
        raise pytest.UsageError(f"--rta-examples: expected >= 1, got {n}")
    return n


@pytest.fixture
def simplex_shield() -> Any:
    """A factory ``simplex_shield(density=1.5, seed=0, advanced=None, horizon_periods=1,
    **scenario_overrides)`` returning a reset :class:`rta.SimplexShield` around the Table II
    scenario with ORCA-Drive as the baseline; ``shield.step(action)`` takes the agent's
    normalised action in ``[-1, 1]^2`` and returns gymnasium's 5-tuple with the decision in
    ``info["rta"]``. Every shield made is closed after the test."""
    from rta.controllers import OrcaDrive
    from rta.highway import SimplexShield, make_env

    made: list[Any] = []

    def factory(
        density: float = 1.5, seed: int = 0, advanced: Any = None, horizon_periods: int = 1, **overrides: Any
    ) -> Any:
        env = make_env(density, seed=seed, **overrides)
        shield = SimplexShield(env, baseline=OrcaDrive(), advanced=advanced, horizon_periods=horizon_periods)
        shield.reset(seed=seed)
        made.append(shield)
        return shield

    yield factory
    for s in made:
        s.close()
