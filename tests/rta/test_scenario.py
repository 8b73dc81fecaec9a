"""The Table II scenario, its validated overrides, its safe initial layout, and the world state."""

from __future__ import annotations

import math

import numpy as np
import pytest

from reach.errors import InvalidInputError, NonFiniteError, UnknownOptionError
from rta.highway import make_env
from rta.highway.adapter import world_from_env
from rta.spec import SafetySpec
from rta.world import VehicleState, WorldSet, WorldState


def test_config_is_table2() -> None:
    env = make_env(1.5, seed=0)
    cfg = env.unwrapped.config
    assert cfg["lanes_count"] == 3 and cfg["vehicles_density"] == 1.5
    assert cfg["policy_frequency"] == 2 and cfg["simulation_frequency"] == 10 and cfg["duration"] == 100
    at = env.unwrapped.action_type
    assert type(at).__name__ == "ContinuousAction"
    assert tuple(at.acceleration_range) == (-5.0, 5.0)
    assert tuple(at.steering_range) == pytest.approx((-math.pi / 6, math.pi / 6))
    w = world_from_env(env)
    assert w.ego.speed_mps == 20.0 and w.ego.lane in (0, 2)
    assert all(o.speed_mps == 15.0 for o in w.others)
    lane = env.unwrapped.road.network.get_lane(("0", "1", 1))
    assert lane.width == 4


@pytest.mark.parametrize("density", [1.0, 1.5, 2.0])
def test_initial_states_pass_the_specs_own_check(density: float) -> None:
    spec = SafetySpec()
    for seed in range(20):
        w = world_from_env(make_env(density, seed=seed))
        v = spec.initial_state_ok(w)
        assert v.ok, (seed, v.describe())


def test_layout_is_deterministic_per_seed() -> None:
    a = world_from_env(make_env(2.0, seed=7)).to_dict()
    b = world_from_env(make_env(2.0, seed=7)).to_dict()
    assert a == b
    c = world_from_env(make_env(2.0, seed=8)).to_dict()
    assert a != c


def test_unsafe_layout_without_the_rule_exists() -> None:
    """The rule matters: highway-env's raw layout violates the check on some seeds."""
    spec = SafetySpec()
    bad = [
        s
        for s in range(30)
        if not spec.initial_state_ok(world_from_env(make_env(2.0, seed=s, safe_initial_state=False))).ok
    ]
    assert bad


def test_unknown_override_is_an_error() -> None:
    with pytest.raises(UnknownOptionError, match=r"unknown config keys \['LANES_COUNT'\].*lower-case: lanes_count"):
        make_env(1.0, seed=0, LANES_COUNT=3)
    with pytest.raises(InvalidInputError, match="expected density > 0"):
        make_env(0.0)


def test_non_continuous_action_is_an_error() -> None:
    with pytest.raises(InvalidInputError, match="expected action type 'ContinuousAction', got 'DiscreteMetaAction'"):
        make_env(1.0, seed=0, action={"type": "DiscreteMetaAction"})


def test_world_state_reads_every_vehicle_including_rear_ones() -> None:
    env = make_env(1.0, seed=0)
    base = env.unwrapped
    # put a vehicle behind the ego in the adjacent lane: the Kinematics observation would drop it
    other = [v for v in base.road.vehicles if v is not base.vehicle][0]
    other.position = base.vehicle.position + np.array([-12.0, 4.0 if base.vehicle.position[1] < 4 else -4.0])
    w = world_from_env(env)
    assert len(w.others) == len(base.road.vehicles) - 1
    assert any(o.x_m < w.ego.x_m for o in w.others)


def test_nan_world_state_is_an_error() -> None:
    with pytest.raises(NonFiniteError, match="VehicleState: expected x_m finite, got nan"):
        VehicleState(float("nan"), 0.0, 0.0, 10.0)
    with pytest.raises(InvalidInputError, match="expected non-negative errors"):
        WorldSet.around(WorldState(VehicleState(0, 0, 0, 10)), position_m=-1.0)


def test_world_state_round_trips_through_dict() -> None:
    w = world_from_env(make_env(1.5, seed=3))
    assert WorldState.from_dict(w.to_dict()) == w
