"""Conformance of the network prediction (rta.spec.network_prediction) on highway-env's own
vehicles: merge, roundabout, intersection, exit, many seeds, and adversarial cases (a vehicle
braking to a stand, one crashed, one aborting a lane change, one choosing another exit at a
junction, one entering the roundabout and yielding). Every vehicle's true footprint at every
simulation step of each window lies in the occupancy predicted at the window's start; the model
broken on purpose (no successors, no heading deviation) is seen to fail."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from highway_env.vehicle.behavior import IDMVehicle

from reach.errors import InvalidInputError
from rta.road_network import NetworkRoad
from rta.spec.network_prediction import NetworkBounds, NetworkVehicle, predict_on_network
from tests.rta._network_campaign import campaign

ENVS = ("merge-v0", "roundabout-v0", "intersection-v0", "exit-v0")


def _idm(env):
    u = env.unwrapped
    return [v for v in u.road.vehicles if isinstance(v, IDMVehicle) and v is not u.vehicle]


def _assert_inside(r, what):
    assert r["checked"] > 0, what
    assert r["outside"] == 0, (what, r["outside"], r["checked"], r["kinds"], r["worst"])
    assert r["crash_reported"] == r["crash_outside"], what  # a crash inside a window: reported


@pytest.mark.parametrize("name", ENVS)
@pytest.mark.parametrize("seed", [0, pytest.param(1, marks=pytest.mark.slow)])
def test_highway_env_vehicles_stay_in_the_prediction(name: str, seed: int) -> None:
    r = campaign(name, seed, 6)
    _assert_inside(r, (name, seed))


def _brake_and_stand(env, k):
    """The first IDM vehicle brakes at 6 m/s^2 to a stand from step 3 on and stays there (its
    followers queue behind it, and may reverse)."""
    vs = _idm(env)
    if k == 3 and vs:
        vs[0].target_speed = 0.0
        env.unwrapped._brake_hard = vs[0]
    v = getattr(env.unwrapped, "_brake_hard", None)
    if v is not None and v in env.unwrapped.road.vehicles:
        v.act = lambda *a, _v=v, **kw: IDMVehicle.act(_v) or _v.action.update(
            acceleration=max(-6.0, -_v.speed / 0.1 if _v.speed > 0 else 0.0))


def _crash_one(env, k):
    vs = _idm(env)
    if k == 8 and len(vs) > 1:
        vs[1].crashed = True


def _abort_changes(env, k):
    """Every vehicle in a lane change goes back to the lane it came from after 0.3 s."""
    u = env.unwrapped
    f = u.config["simulation_frequency"]
    seen = u.__dict__.setdefault("_changing_since", {})
    for v in _idm(env):
        if v.lane_index != v.target_lane_index and v.lane_index[:2] == v.target_lane_index[:2]:
            t0 = seen.setdefault(id(v), k)
            if k - t0 == int(0.3 * f):
                v.target_lane_index = v.lane_index
        else:
            seen.pop(id(v), None)


def _reroute(env, k):
    """Near a lane's end every vehicle picks a destination at random (either exit of a junction)."""
    u = env.unwrapped
    net = u.road.network
    rng = np.random.default_rng(k)
    for v in _idm(env):
        lane = net.get_lane(v.target_lane_index)
        s, _ = lane.local_coordinates(v.position)
        if lane.length - 8.0 < s < lane.length - 3.0 and k % 3 == 0:
            nodes = list(net.graph.get(v.target_lane_index[1], {}).keys())
            if nodes:
                nxt = nodes[int(rng.integers(len(nodes)))]
                v.route = [v.target_lane_index, (v.target_lane_index[1], nxt, None)]


def _yield_at_entry(env, k):
    """A vehicle placed on the ring just before the south entry while one enters it: the entering
    vehicle yields (IDM on the ring lane ahead of it) and both are checked."""
    u = env.unwrapped
    if k != 0:
        return
    net = u.road.network
    ring = net.get_lane(("sx", "se", 0))
    entry = net.get_lane(("ses", "se", 0))
    for lane, s, speed in ((ring, ring.length - 12.0, 8.0), (entry, entry.length - 20.0, 8.0)):
        v = IDMVehicle(u.road, lane.position(s, 0.0), lane.heading_at(s), speed)
        v.plan_route_to("nxr")
        u.road.vehicles.append(v)


ADVERSARIAL = {
    "brake_stand": ("merge-v0", _brake_and_stand), "brake_stand_ring": ("roundabout-v0", _brake_and_stand),
    "crashed": ("intersection-v0", _crash_one), "crashed_exit": ("exit-v0", _crash_one),
    "abort_merge": ("merge-v0", _abort_changes), "abort_exit": ("exit-v0", _abort_changes),
    "junction": ("intersection-v0", _reroute), "junction_ring": ("roundabout-v0", _reroute),
    "yield": ("roundabout-v0", _yield_at_entry),
}


@pytest.mark.parametrize("case", sorted(ADVERSARIAL))
def test_adversarial_vehicles_stay_in_the_prediction(case: str) -> None:
    name, hook = ADVERSARIAL[case]
    r = campaign(name, 3, 6, hook=hook)
    _assert_inside(r, case)


@pytest.mark.slow
@pytest.mark.parametrize("name", ENVS)
def test_campaign_many_seeds(name: str) -> None:
    for seed in range(2, 22):
        _assert_inside(campaign(name, seed, 10), (name, seed))


def _broken(name, seed, **kw):
    return campaign(name, seed, 6, **kw)


def _skewed(env):
    """Two vehicles at the road's outer edge (exit-v0's lane 0, 2.4 m off its centre) heading
    0.7 rad off the road: steering_control brings them back, their corners first leave the lane."""
    u = env.unwrapped
    lane = u.road.network.get_lane(("0", "1", 0))
    for s in (40.0, 120.0):
        v = IDMVehicle(u.road, lane.position(s, -2.4), -0.7, 20.0)
        v.enable_lane_change = False
        u.road.vehicles.append(v)


def _force_changes(env, k):
    """At steps 2 and 9 every IDM vehicle that may change lanes starts a change into a side lane
    (what MOBIL does when its timer fires): the lateral bound's worst case, at two phases."""
    u = env.unwrapped
    if k not in (2, 9):
        return
    for v in _idm(env):
        sides = [j for j in u.road.network.side_lanes(v.lane_index)
                 if u.road.network.get_lane(j).is_reachable_from(v.position)]
        if sides and v.lane_index == v.target_lane_index and abs(v.speed) >= 1:
            v.target_lane_index = sides[k % len(sides)]


def test_forced_lane_changes_stay_in_the_prediction_and_a_quarter_of_the_lateral_bound_fails() -> None:
    """The derived lateral bound holds the forced changes; it is loose (0.4 of it: 1 step outside,
    0.5: none on these runs), so the break is a quarter: outside, every step reported lateral."""
    for name in ("exit-v0", "merge-v0"):
        _assert_inside(campaign(name, 0, 4, hook=_force_changes), name)
    r = campaign("exit-v0", 0, 4, hook=_force_changes, bounds=NetworkBounds(lateral_speed_scale=0.25))
    assert r["outside"] > 0 and r["reported"] == r["outside"] == r["kinds"]["lateral"], r["kinds"]


def test_a_skewed_vehicle_stays_in_the_prediction_and_fails_without_the_heading_bound(monkeypatch) -> None:
    import rta.spec.network_prediction as npd
    _assert_inside(campaign("exit-v0", 0, 3, setup=_skewed), "skewed")
    monkeypatch.setattr(npd, "heading_bound", lambda *a: 0.0)
    r = campaign("exit-v0", 0, 3, setup=_skewed)
    assert r["outside"] > 0 and r["reported"] == r["outside"]


def test_dropping_the_successors_fails(monkeypatch) -> None:
    monkeypatch.setattr(NetworkRoad, "successors", lambda self, lid: ())
    assert _broken("intersection-v0", 0)["outside"] > 0


def test_inputs_are_checked() -> None:
    import rta.highway as rh
    env = rh.make("merge-v0", action="meta", seed=0)
    road = NetworkRoad.from_env(env)
    env.close()
    v = NetworkVehicle(0.0, 0.0, 0.0, 10.0)
    with pytest.raises(InvalidInputError):
        predict_on_network([v], road, NetworkBounds(), [0.0])
    with pytest.raises(InvalidInputError):
        predict_on_network([dataclasses.replace(v, x_m=5000.0)], road, NetworkBounds(), [0.0, 1.0])
    with pytest.raises(InvalidInputError):
        NetworkBounds(lane_tolerance_m=-1.0)
