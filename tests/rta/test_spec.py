"""phi_safe: the point check against highway-env's own collision detection, and the set check
on hand-built cases whose answer is known."""

from __future__ import annotations

import math

import numpy as np
from highway_env import utils as hutils
from hypothesis import given
from hypothesis import strategies as st

from reach import BicycleParams, Interval, reach_bicycle
from rta.spec import Assumptions, SafetySpec
from rta.world import VehicleState, WorldSet, WorldState

SPEC0 = SafetySpec(clearance_m=0.0)


def polygon(v: VehicleState) -> np.ndarray:
    c = v.corners()
    return np.vstack([c, c[:1]])


@st.composite
def close_pairs(draw: st.DrawFn) -> WorldState:
    ego = VehicleState(0.0, draw(st.floats(0.0, 8.0)), draw(st.floats(-0.3, 0.3)), 20.0)
    other = VehicleState(draw(st.floats(-8, 8)), ego.y_m + draw(st.floats(-4, 4)), draw(st.floats(-0.5, 0.5)), 15.0)
    return WorldState(ego, (other,))


@given(close_pairs())
def test_point_check_agrees_with_highway_env_collisions(w: WorldState) -> None:
    intersecting, _, _ = hutils.are_polygons_intersecting(
        polygon(w.ego), polygon(w.others[0]), np.zeros(2), np.zeros(2)
    )
    verdict = SPEC0.explain(w)
    if verdict.violation is not None and verdict.violation.kind == "off-road":
        return
    assert verdict.ok == (not intersecting)


def test_point_check_off_road() -> None:
    w = WorldState(VehicleState(0.0, 9.5, 0.0, 20.0))
    v = SafetySpec().explain(w)
    assert not v.ok and v.violation.kind == "off-road"


def test_clearance_applies_ahead_not_behind() -> None:
    spec = SafetySpec(clearance_m=1.0)
    ahead = WorldState(VehicleState(0, 0, 0, 20), (VehicleState(5.5, 0, 0, 15),))
    behind = WorldState(VehicleState(0, 0, 0, 20), (VehicleState(-5.5, 0, 0, 15),))
    assert not spec.is_safe(ahead)  # 0.5 m gap to a leader < 1 m
    assert spec.is_safe(behind)  # the follower is responsible for its gap


def flowpipe(state, accel, steer, periods=4):
    init = Interval.from_center_radius(state, [0.05, 0.05, 0.005, 0.05])
    u = Interval([accel - 0.01, steer - 0.001], [accel + 0.01, steer + 0.001])
    return reach_bicycle(init, u, periods, params=BicycleParams.table2())


def test_check_stopped_car_ahead_is_a_clearance_violation() -> None:
    w = WorldState(VehicleState(0, 0, 0, 20), (VehicleState(40.0, 0, 0, 0.0),))
    fp = flowpipe([0, 0, 0, 20], 0.0, 0.0)
    v = SafetySpec().check(fp, WorldSet.around(w), Assumptions())
    assert not v.ok and v.violation.kind == "clearance" and v.violation.vehicle == 0
    # at 20 m/s the ego covers 40 m - 5 m in 1.75 s: the violation is found before the end
    assert v.violation.step < len(fp.step_sets) - 1


def test_check_open_road_is_safe() -> None:
    w = WorldState(VehicleState(0, 4, 0, 20), (VehicleState(120.0, 4, 0, 15.0), VehicleState(-60.0, 0, 0, 15.0)))
    fp = flowpipe([0, 4, 0, 20], 0.0, 0.0)
    assert SafetySpec().check(fp, WorldSet.around(w), Assumptions()).ok


def test_check_off_road_when_steering_out() -> None:
    w = WorldState(VehicleState(0, 8, 0, 20))
    fp = flowpipe([0, 8, 0, 20], 0.0, 0.2)
    v = SafetySpec().check(fp, WorldSet.around(w), Assumptions())
    assert not v.ok and v.violation.kind == "off-road"


def test_check_cut_in_in_front_of_a_fast_follower() -> None:
    """Entering lane 1 just ahead of a follower at 25 m/s breaks rule R3."""
    w = WorldState(VehicleState(0, 0, 0, 15), (VehicleState(-8.0, 4.0, 0, 25.0),))
    fp = flowpipe([0, 0, 0, 15], 0.0, math.radians(6))
    v = SafetySpec().check(fp, WorldSet.around(w), Assumptions())
    assert not v.ok and v.violation.kind in ("cut-in", "clearance")


def test_check_uses_the_assumption_model_of_the_leader() -> None:
    """A leader 1.4 m ahead at the ego's speed: clear if it keeps its speed along the road (no
    slip: a constant-speed leader that may start a lane change loses x progress), a violation if
    it may brake as the assumptions allow (6 m/s^2)."""
    w = WorldState(VehicleState(0, 0, 0, 20), (VehicleState(6.4, 0, 0, 20.0),))
    spec = SafetySpec(clearance_m=0.5)
    fp = flowpipe([0, 0, 0, 20], 0.0, 0.0, periods=1)
    assert spec.is_safe(w)
    assert spec.check(fp, WorldSet.around(w), Assumptions(accel_min_mps2=0.0, accel_max_mps2=0.0, slip_max_rad=0.0)).ok
    v = spec.check(fp, WorldSet.around(w), Assumptions())
    assert not v.ok and v.violation.kind == "clearance" and v.violation.step > 0


def _cut_in_then_brake(follower_x: float, follower_speed: float) -> tuple[object, WorldSet]:
    """The ego at 15 m/s in lane 0 steers into lane 1 for one period, then brakes at 5 m/s^2
    (its declared bound) for three, with a follower in lane 1."""
    from reach import Interval as Iv

    w = WorldState(VehicleState(0, 0, 0, 15), (VehicleState(follower_x, 4.0, 0, follower_speed),))
    inputs = [Iv([0.0, 0.12], [0.0, 0.12]), Iv([-5.0, -0.12], [-5.0, -0.12]), Iv([-5.0, 0.0], [-5.0, 0.0]),
              Iv([-5.0, 0.0], [-5.0, 0.0])]
    S0 = Interval([0, 0, 0, 15], [0, 0, 0, 15])
    fp = reach_bicycle(S0, inputs, 4, params=BicycleParams.table2(min_speed_mps=0.0, max_speed_mps=20.0))
    return fp, WorldSet.around(w)


def test_cut_in_is_judged_at_the_entry_then_the_follower_is_responsible() -> None:
    """R3 (RSS): with the follower's safe distance at the entry, braking afterwards within the
    declared bound is allowed; the same manoeuvre in front of a closer follower is a cut-in,
    reported at the entry sub-step."""
    spec = SafetySpec()
    fp, ws = _cut_in_then_brake(-20.0, 15.0)  # the per-sub-step rule rejected this (braking at 1.1 s)
    v = spec.check(fp, ws, Assumptions())
    assert v.ok, v.describe()
    fp, ws = _cut_in_then_brake(-14.0, 15.0)
    v = spec.check(fp, ws, Assumptions())
    assert not v.ok and v.violation.kind == "cut-in"
    # the entry: the first sub-step whose occupancy reaches lane 1 (y >= 2 m minus the width)
    from reach import ego_occupancy_hulls

    lo, hi = ego_occupancy_hulls(fp.step_sets)
    lanes1 = [j for j in range(len(fp.step_sets)) if hi[j, 1] > 2.0]
    assert v.violation.step == lanes1[0]


def test_lane_change_heading_bound_holds_for_highway_env_vehicles() -> None:
    """The assumption against highway-env itself: IDM/MOBIL vehicles changing two lanes at
    speeds from 1 to 20 m/s keep ``|heading| <= lane_change_heading_max_rad``; at 8 m/s and below
    they reach pi/4, past 0.5 rad (the bound before), so a tighter default would be unsound."""
    from highway_env.vehicle.behavior import IDMVehicle

    from rta.highway import make_env
    from rta.spec import Assumptions

    bound = Assumptions().lane_change_heading_max_rad
    worst = 0.0
    for v0 in (1.0, 2.0, 4.0, 8.0, 14.0, 20.0):
        env = make_env(1.0, seed=0, vehicles_count=0, safe_initial_state=False)
        road = env.unwrapped.road
        v = IDMVehicle(road, road.network.get_lane(("0", "1", 2)).position(300.0, 0.0), 0.0, v0, target_speed=v0)
        road.vehicles.append(v)
        v.target_lane_index = ("0", "1", 0)
        for _ in range(150):
            v.act()
            v.step(0.1)
            worst = max(worst, abs(v.heading))
    assert 0.5 < worst <= bound + 1e-9


def test_blind_lane_vehicle_two_lanes_over_may_change_into_it() -> None:
    """The ego standing with its centre at y = 0.6 m (3.4 m from lane 1's centre) and its
    nose poking into lane 1: a lane-keeping vehicle in lane 2 beside it does not see it
    (MOBIL's lane check) and may change into lane 1, so standing there is not safe. With the
    ego's centre 2.5 m from lane 1's (y = 1.5 m: visible) the same vehicle is trusted to stay."""
    spec = SafetySpec()
    other = VehicleState(1.0, 8.0, 0.0, 2.0)
    for y, heading, expect_ok in ((0.6, 0.3, False), (1.5, 0.1, True)):
        w = WorldState(VehicleState(0.0, y, heading, 0.0), (other,))
        fp = flowpipe([0.0, y, heading, 0.0], 0.0, 0.0, periods=2)
        v = spec.check(fp, WorldSet.around(w), Assumptions())
        assert v.ok is expect_ok, (y, v)
        if not expect_ok:
            assert v.violation.kind == "clearance" and v.violation.vehicle == 0
    # the same situation with a vehicle that sees the ego from anywhere
    w = WorldState(VehicleState(0.0, 0.6, 0.3, 0.0), (other,))
    fp = flowpipe([0.0, 0.6, 0.3, 0.0], 0.0, 0.0, periods=2)
    assert spec.check(fp, WorldSet.around(w), Assumptions(lane_visibility_margin_m=10.0)).ok


def test_highway_env_mobil_ignores_a_vehicle_more_than_3_m_off_the_lane_centre() -> None:
    """What ``Assumptions.lane_visibility_margin_m`` (1 m) rests on: highway-env's
    ``Road.neighbour_vehicles`` (MOBIL's and IDM's view of a lane) finds a vehicle whose
    centre is 2.9 m from the lane centre and misses one 3.1 m away."""
    from highway_env.vehicle.behavior import IDMVehicle
    from highway_env.vehicle.kinematics import Vehicle

    from rta.highway import make_env
    from rta.spec import Assumptions

    far = SafetySpec().lane_width_m / 2 + Assumptions().lane_visibility_margin_m
    for y, seen in ((4.0 - (far - 0.1), True), (4.0 - (far + 0.1), False)):
        env = make_env(1.0, seed=0, vehicles_count=0, safe_initial_state=False)
        road = env.unwrapped.road
        road.vehicles.clear()
        changer = IDMVehicle(road, [300.0, 8.0], 0.0, 5.0)
        ego = Vehicle(road, [303.0, y], 0.15, 0.0)
        road.vehicles += [changer, ego]
        front, rear = road.neighbour_vehicles(changer, ("0", "1", 1))
        assert (front is ego) is seen


def test_lanes_covered_of_a_diverged_band_is_the_road_and_immediate() -> None:
    """A reach set that diverged (kilometres wide, or infinite) covers every lane; counting
    them must not loop over the integers in between (it took 25 s per PO4 cell)."""
    import time

    from rta.spec import SafetySpec

    s = SafetySpec()
    t0 = time.perf_counter()
    assert s.lanes_covered(-1e12, 1e12) == set(range(s.lanes))
    assert s.lanes_covered(float("-inf"), float("inf")) == set(range(s.lanes))
    assert s.lanes_covered(5e9, 6e9) == set() and s.lanes_covered(-6e9, -5e9) == set()
    assert s.lanes_covered(1.9, 2.1) == {0, 1} and s.lanes_covered(-2.5, -2.1) == set()
    assert time.perf_counter() - t0 < 1.0
