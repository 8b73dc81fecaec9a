"""ORCA-Drive: its commands, its sound command_set, and its behaviour on known situations."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rta.controllers import ActuatorLimits, OrcaDrive
from rta.highway.adapter import world_from_env
from rta.world import VehicleState, WorldSet, WorldState

CTL = OrcaDrive()
LIM = ActuatorLimits()


@st.composite
def world_sets(draw: st.DrawFn) -> WorldSet:
    ego = VehicleState(
        0.0,
        draw(st.sampled_from([0.0, 4.0, 8.0])) + draw(st.floats(-0.5, 0.5)),
        draw(st.floats(-0.15, 0.15)),
        draw(st.floats(0.0, 20.0)),
    )
    others = []
    for _ in range(draw(st.integers(0, 5))):
        others.append(
            VehicleState(
                draw(st.floats(-40, 60)), draw(st.sampled_from([0.0, 4.0, 8.0])), 0.0, draw(st.floats(0.0, 25.0))
            )
        )
    w = WorldState(ego, tuple(o for o in others if abs(o.x_m) > 6 or abs(o.y_m - ego.y_m) > 3))
    return WorldSet.around(
        w,
        position_m=draw(st.floats(0.0, 1.0)),
        heading_rad=draw(st.floats(0.0, 0.05)),
        speed_mps=draw(st.floats(0.0, 1.0)),
    )


@settings(max_examples=8)
@given(world_sets(), st.integers(0, 10_000))
def test_command_set_contains_sampled_commands(ws: WorldSet, seed: int) -> None:
    box = CTL.command_set(ws)
    rng = np.random.default_rng(seed)
    escapes = 0
    for _ in range(1000 if len(ws.nominal.others) <= 2 else 300):
        w = ws.sample(rng)
        a, s = CTL.command(w)
        escapes += int(not box.contains_point([a, s], tol=1e-9))
    assert escapes == 0


@given(world_sets())
def test_commands_inside_the_actuator_box(ws: WorldSet) -> None:
    a, s = CTL.command(ws.nominal)
    assert LIM.contains(a, s)


def test_brakes_behind_a_stopped_car() -> None:
    w = WorldState(
        VehicleState(0, 0, 0, 20),
        (VehicleState(45, 0, 0, 0.0), VehicleState(0, 4, 0, 20.0), VehicleState(10, 4, 0, 20.0)),
    )
    a, _ = CTL.command(w)
    assert a <= -4.9


def test_keeps_speed_on_an_open_road_in_the_target_lane() -> None:
    w = WorldState(VehicleState(0, 4, 0, 20))
    a, s = CTL.command(w)
    assert abs(a) < 1e-9 and abs(s) < 1e-9


def test_moves_toward_the_target_lane() -> None:
    w = WorldState(VehicleState(0, 0, 0, 20))
    _, s = CTL.command(w)
    assert s > 0  # lane 0 -> lane 1 is +y


def test_reads_rear_vehicles() -> None:
    """A fast car behind in the target lane forbids the lane change that an empty road allows."""
    free = WorldState(VehicleState(0, 0, 0, 20))
    busy = WorldState(VehicleState(0, 0, 0, 20), (VehicleState(-8, 4, 0, 30.0),))
    assert CTL.decide(free).velocity[1] > 0.5
    assert CTL.decide(busy).velocity[1] < CTL.decide(free).velocity[1]


def test_to_action_round_trip() -> None:
    for a, s in [(-5, -math.pi / 6), (0, 0), (2.5, 0.1), (5, math.pi / 6)]:
        assert np.allclose(LIM.from_action(LIM.to_action(a, s)), (a, s))


def test_avo_keeps_speed_on_an_open_road_and_avoids_a_stopped_car() -> None:
    from rta.controllers.avo import Avo

    avo = Avo()
    open_road = WorldState(VehicleState(0.0, 0.0, 0.0, 15.0), ())
    a, s = avo.command(open_road)
    assert a > 0 and s > 0  # speeds up, steers toward the target lane (y = 4 m)
    blocked = WorldState(VehicleState(0.0, 4.0, 0.0, 20.0),
                         (VehicleState(25.0, 4.0, 0.0, 0.0, crashed=True), VehicleState(20.0, 0.0, 0.0, 20.0),
                          VehicleState(20.0, 8.0, 0.0, 20.0)))
    a, s = avo.command(blocked)
    assert a < -1.0  # both sides taken: it brakes


def test_blocked_target_lane_drops_behind_the_vehicle_beside() -> None:
    """Target lane 1 blocked by a vehicle beside and ahead: ORCA-Drive aims below its speed
    (to merge behind it); beside and behind: it keeps V_target (to pass)."""
    orca = OrcaDrive()
    ahead = WorldState(VehicleState(0, 8, 0, 15), (VehicleState(2.0, 4.0, 0, 14.0),))
    pref = orca.preferred_velocity(ahead)
    assert pref[0] <= 14.0 - orca.config.merge_drop_mps + 1e-9
    behind = WorldState(VehicleState(0, 8, 0, 15), (VehicleState(-3.0, 4.0, 0, 14.0),))
    assert orca.preferred_velocity(behind)[0] > 19.0


def test_target_lane_preferred_over_a_free_lane_until_reached() -> None:
    """Before the target lane is reached, a free current lane does not beat a target lane
    whose leader is 7 m/s slower (the margin is 8 m/s); afterwards it does."""
    world = WorldState(VehicleState(0, 8, 0, 15), (VehicleState(25.0, 4.0, 0, 13.0),))
    orca = OrcaDrive()
    assert orca.preferred_lane(world) == 1
    orca._reached_target = True
    assert orca.preferred_lane(world) == 2


def test_vehicles_behind_get_orca_half_planes() -> None:
    """ORCA-Drive reads the full world state: a faster vehicle closing from behind in the ego's
    lane gets its velocity-obstacle half-plane, and the half-plane excludes standing still."""
    w = WorldState(VehicleState(0, 4, 0, 10.0), (VehicleState(-9.0, 4.0, 0, 20.0),))
    lines = OrcaDrive().orca_lines(w)
    assert len(lines) == 1
    assert lines[0].violation(np.array([0.0, 0.0])) > 0  # braking to a stop is not permitted by it


@pytest.mark.parametrize("lane_y", [4.0, 8.0])
@pytest.mark.parametrize("spare_m", [0.0, 2.0, 10.0, 30.0])
@pytest.mark.parametrize("v0", [10.0, 15.0, 20.0])
def test_stops_before_a_roadblock_in_highway_env(v0: float, spare_m: float, lane_y: float) -> None:
    """Closed loop in highway-env: crashed vehicles standing across all three lanes, the ego
    approaching at ``v0`` from any distance at which braking at the actuator bound still stops
    it (``v0²/2b + v0 h`` plus footprints and clearance): ORCA-Drive must stop without a
    collision (the RSS stopping lines, charged with the Euler distances of a whole period)."""
    from rta.highway import env_from_world

    b, h = 5.0, 0.1
    gap = v0 * v0 / (2 * b) + v0 * h + CTL.config.clearance_m + spare_m
    x_block = 5.0 + gap
    block = tuple(VehicleState(x_block, y, 0.0, 0.0, crashed=True) for y in (0.0, 4.0, 8.0))
    env = env_from_world(WorldState(VehicleState(0.0, lane_y, 0.0, v0), block))
    for _ in range(40):
        w = world_from_env(env)
        env.step(LIM.to_action(*CTL.command(w)))
        assert not env.unwrapped.vehicle.crashed, f"hit the roadblock: v0={v0:.2f}, gap={gap:.2f}"
        if env.unwrapped.vehicle.speed < 0.05:
            break
    assert env.unwrapped.vehicle.speed < 0.5
