"""Theorem 1's invariant over random traces in highway-env, with ORCA-Drive as BC behind the
monitor and random / constant / bang-bang / adversarial ACs (hypothesis; the CI profile runs a
few short traces, ``HYPOTHESIS_PROFILE=slow`` many more)."""

from __future__ import annotations

from hypothesis import given, settings

from reach import BicycleParams, Interval, reach_bicycle
from rta.controllers import ActuatorLimits, OrcaDrive
from rta.highway import make_env
from rta.mode_manager import Mode
from rta.monitor import RuntimeMonitor
from rta.spec import SafetySpec
from rta.testing import advanced_controllers, scenario_seeds
from rta.world import WorldSet, WorldState

SPEC = SafetySpec()
PARAMS = BicycleParams.table2(min_speed_mps=0.0, max_speed_mps=20.0)
DECISIONS = 16


def one_period_safe(world: WorldState, cmd: tuple[float, float]) -> bool:
    """R(s, u, Δt) ⊆ phi_safe, recomputed outside the monitor."""
    ws = WorldSet.around(world)
    fp = reach_bicycle(ws.ego_set, Interval([cmd[0], cmd[1]], [cmd[0], cmd[1]]), 1, params=PARAMS)
    return SPEC.check(fp, ws).ok


@settings(max_examples=3, deadline=None)
@given(scenario_seeds(), advanced_controllers())
def test_invariant_holds_at_every_decision(scenario, ac) -> None:
    density, seed = scenario
    env = make_env(density, seed=seed)
    monitor = RuntimeMonitor(ac, OrcaDrive())
    lim = ActuatorLimits()
    world = WorldState.from_env(env)
    assert SPEC.initial_state_ok(world).ok  # condition (1)
    modes = []
    for _ in range(DECISIONS):
        d = monitor.decide(world)
        modes.append(d.mode)
        assert SPEC.is_safe(world), f"s not in phi_safe at t={world.time_s}: {SPEC.explain(world).describe()}"
        if d.mode is Mode.AC:
            assert one_period_safe(world, d.command)
            # AC -> BC exactly when the check fails; BC -> AC only from phi_rec
            assert d.verdicts.ac_reach_safe and not d.verdicts.ac_fault
        _, _, terminated, truncated, _ = env.step(lim.to_action(*d.command))
        world = WorldState.from_env(env)
        assert not env.unwrapped.vehicle.crashed, f"collision at t={world.time_s} with AC {ac.name}"
        if terminated or truncated:
            break
    # replay: a fresh monitor on the recorded worlds gives the same modes
    replay = RuntimeMonitor(ac, OrcaDrive())
    assert [replay.decide(h.world).mode for h in monitor.history] == modes
