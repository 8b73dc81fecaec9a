"""A pytest plugin (entry point ``simplex_drive``): test your own policy behind the monitor.

Fixtures and options:

* ``simplex_shield`` — a factory ``simplex_shield(density=1.5, seed=0, advanced=None,
  horizon_periods=1, *, intervention="switch", bc_filter=False, progress_periods=...)`` (k = 1: a
  black-box proposal needs no bound; docs/evaluation.md) returning a reset
  :class:`rta.highway.SimplexShield` around the Table II scenario with ORCA-Drive as the baseline;
  it takes the monitor's whole configuration by the names of :class:`rta.trace.Trace`'s fields
  (a :func:`rta.testing.monitor_configs` draw: ``simplex_shield(**config)``);
* ``rta_examples`` — the number of examples asked for with ``--rta-examples N`` (default 5),
  for ``hypothesis.settings(max_examples=...)`` or a plain loop over seeds.
"""

from __future__ import annotations

from typing import Any

import pytest

from rta.constants import POLICY_PERIOD_S, SUBSTEPS_PER_PERIOD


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


#: the monitor's settings the factory sets beside what SimplexShield takes (validated by a
#: throwaway RuntimeMonitor, then set on the shield's own)
_MONITOR_SETTINGS = ("bc_filter", "creep_accel_mps2", "block_lookahead_m", "stall_speed_mps", "resume_speed_mps",
                     "filter_iterations")
_SHIELD_DEFAULT: Any = object()  # progress_periods: the shield's own default


@pytest.fixture
def simplex_shield() -> Any:
    """A factory ``simplex_shield(density=1.5, seed=0, advanced=None, horizon_periods=1, *,
    intervention="switch", bc_filter=False, progress_periods=<the shield's default>,
    creep_accel_mps2=1.0, block_lookahead_m=60.0, stall_speed_mps=10.0, resume_speed_mps=12.0,
    filter_iterations=4, period_s=0.5, substeps=5, **scenario_overrides)`` returning a reset
    :class:`rta.SimplexShield` around the Table II scenario with ORCA-Drive as the baseline;
    ``shield.step(action)`` takes the agent's normalised action in ``[-1, 1]^2`` and returns
    gymnasium's 5-tuple with the decision in ``info["rta"]``. The monitor's keywords are those of
    :class:`rta.monitor.RuntimeMonitor` (and :class:`rta.trace.Trace`'s fields: a
    :func:`rta.testing.monitor_configs` draw is ``simplex_shield(**config)``); ``period_s`` and
    ``substeps`` set the environment's ``policy_frequency`` and ``simulation_frequency`` (the shield
    reads its plant from them) and ORCA-Drive's. Every shield made is closed after the test."""
    import inspect

    from rta.controllers import OrcaDrive
    from rta.highway import SimplexShield, make_env
    from rta.monitor import RuntimeMonitor
    from rta.trace import plant_config

    made: list[Any] = []

    def factory(
        density: float = 1.5,
        seed: int = 0,
        advanced: Any = None,
        horizon_periods: int = 1,
        *,
        intervention: str = "switch",
        bc_filter: bool = False,
        progress_periods: Any = _SHIELD_DEFAULT,
        creep_accel_mps2: float = 1.0,
        block_lookahead_m: float = 60.0,
        stall_speed_mps: float = 10.0,
        resume_speed_mps: float = 12.0,
        filter_iterations: int = 4,
        period_s: float = POLICY_PERIOD_S,
        substeps: int = SUBSTEPS_PER_PERIOD,
        **overrides: Any,
    ) -> Any:
        if isinstance(advanced, str):  # a registry name (rta.registry.parse), e.g. "ppo-shield"
            from rta.registry import make

            advanced = make(advanced)
        if progress_periods is _SHIELD_DEFAULT:
            progress_periods = inspect.signature(SimplexShield).parameters["progress_periods"].default
        settings = {"bc_filter": bc_filter, "creep_accel_mps2": creep_accel_mps2,
                    "block_lookahead_m": block_lookahead_m, "stall_speed_mps": stall_speed_mps,
                    "resume_speed_mps": resume_speed_mps, "filter_iterations": filter_iterations}
        # every keyword validated as the monitor validates it, before an environment is made
        checked = RuntimeMonitor(None, None, horizon_periods=horizon_periods, intervention=intervention,
                                 progress_periods=progress_periods, period_s=period_s, substeps=substeps, **settings)
        env = make_env(density, seed=seed, **{**plant_config(period_s, substeps), **overrides})
        shield = SimplexShield(env, baseline=OrcaDrive(period_s=period_s, substeps=substeps), advanced=advanced,
                               horizon_periods=horizon_periods, intervention=intervention,
                               progress_periods=progress_periods)
        for k in _MONITOR_SETTINGS:
            setattr(shield.monitor, k, getattr(checked, k))
        shield.reset(seed=seed)
        made.append(shield)
        return shield

    yield factory
    for s in made:
        s.close()
