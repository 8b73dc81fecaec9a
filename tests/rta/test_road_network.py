"""rta.road_network: every lane of highway-env's road networks read with highway-env's own
coordinates, its graph as highway-env's vehicles move on it, and sound polygons: the outer
contains each lane's true region, the inner lies in it (by highway-env's local_coordinates)."""

from __future__ import annotations

import warnings

import numpy as np
import pytest
import shapely

import rta.lane_polygons as lane_polygons
from reach.errors import InvalidInputError
from rta.road_network import NetworkRoad

gym = pytest.importorskip("gymnasium")
pytest.importorskip("highway_env")

ENVS = {
    "highway-v0": {"vehicles_count": 1},
    "highway-v0/2-lanes": {"vehicles_count": 1, "lanes_count": 2},
    "exit-v0": {},
    "merge-v0": {},
    "roundabout-v0": {},
    "racetrack-v0": {},
    "intersection-v0": {},
    "u-turn-v0": {},
}
REGION_SAMPLES = 2000  # per lane: interior and boundary (r = +-w/2, s = 0 and length)
BOUNDARY_SAMPLES = 2000  # per lane, along the inner polygon's rings, beside its vertices


def _env(key: str):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        env = gym.make(key.split("/")[0], config=ENVS[key])
        env.reset(seed=0)
    return env


@pytest.fixture(scope="module")
def networks() -> dict:
    out = {}
    for key in ENVS:
        env = _env(key)
        out[key] = (env.unwrapped.road.network, NetworkRoad.from_env(env))
        env.close()
    out["poly"] = _poly_network()
    return out


def _poly_network():
    """A synthetic network of the poly-lane kinds (no environment of the list has one): a
    fixed-width lane on a bend through points 3.3 m apart (knots between highway-env's 1 m
    samples), a PolyLane with its own boundaries on a gentler bend, one after the other."""
    from highway_env.road.lane import PolyLane, PolyLaneFixedWidth
    from highway_env.road.road import RoadNetwork

    net = RoadNetwork()
    th = np.linspace(0.0, np.pi / 2, 25)
    pts = [(30 * np.sin(t), 30 * (1 - np.cos(t))) for t in th]
    net.add_lane("p0", "p1", PolyLaneFixedWidth(pts, width=4.0))
    end = np.array(pts[-1])
    u = np.linspace(0.0, 40.0, 15)
    centre = [tuple(end + (0.4 * x, x + 0.002 * x * x)) for x in u]
    left = [tuple(np.array(c) + (-2.3, 0.0)) for c in centre]
    right = [tuple(np.array(c) + (2.3, 0.0)) for c in centre]
    net.add_lane("p1", "p2", PolyLane(centre, left, right))
    return net, NetworkRoad.from_network(net)


KEYS = [*ENVS, "poly"]


def _region_points(lane, rng: np.random.Generator) -> np.ndarray:
    """REGION_SAMPLES points of the lane's true region {position(s, r)}: half interior, half on
    its four edges."""
    n4 = REGION_SAMPLES // 8
    length = lane.length_m
    s = np.concatenate([rng.uniform(0, length, REGION_SAMPLES // 2 + 2 * n4), np.zeros(n4), np.full(n4, length)])
    unit = np.concatenate([rng.uniform(-1, 1, REGION_SAMPLES // 2), np.ones(n4), -np.ones(n4),
                           rng.uniform(-1, 1, 2 * n4)])
    return np.array([lane.position(si, ui * lane.width_at(si) / 2) for si, ui in zip(s, unit, strict=True)])


@pytest.mark.parametrize("key", KEYS)
def test_outer_polygon_contains_every_lanes_region(networks, key: str) -> None:
    _, road = networks[key]
    rng = np.random.default_rng(0)
    checked = 0
    for lid, lane in road.lanes.items():
        p = _region_points(lane, rng)
        inside = shapely.contains_xy(lane.outer, p[:, 0], p[:, 1])
        assert inside.all(), (lid, lane.kind, p[~inside][:3])
        assert shapely.contains_xy(road.drivable_outer, p[:, 0], p[:, 1]).all(), lid
        checked += len(p)
    assert checked >= REGION_SAMPLES * len(road.lanes)


def _ring_points(poly, n: int) -> np.ndarray:
    rings = [g for part in getattr(poly, "geoms", [poly]) for g in (part.exterior, *part.interiors)]
    total = sum(r.length for r in rings)
    out = []
    for r in rings:
        k = max(8, int(n * r.length / total))
        pts = shapely.line_interpolate_point(r, np.linspace(0.0, r.length, k))
        out.append(shapely.get_coordinates(pts))
        out.append(np.asarray(r.coords))
    return np.vstack(out)


def _inside_by_highway_env(hw_lane, p: np.ndarray) -> np.ndarray:
    ok = np.empty(len(p), bool)
    for k, q in enumerate(p):
        s, r = hw_lane.local_coordinates(q)
        ok[k] = abs(r) <= hw_lane.width_at(s) / 2 + 1e-9 and 0.0 <= s <= hw_lane.length
    return ok


@pytest.mark.parametrize("key", KEYS)
def test_inner_polygon_lies_in_every_lanes_region(networks, key: str) -> None:
    net, road = networks[key]
    for lid, lane in road.lanes.items():
        assert not lane.inner.is_empty and lane.inner.area > 0.9 * lane.outer.area, lid
        p = _ring_points(lane.inner, BOUNDARY_SAMPLES)
        assert len(p) >= BOUNDARY_SAMPLES
        ok = _inside_by_highway_env(net.get_lane(lid), p)
        assert ok.all(), (lid, lane.kind, p[~ok][:3])
    assert road.drivable_inner.within(road.drivable_outer)


@pytest.mark.parametrize("key", KEYS)
def test_coordinates_are_highway_envs_own(networks, key: str) -> None:
    net, road = networks[key]
    rng = np.random.default_rng(1)
    for lid, lane in road.lanes.items():
        hw = net.get_lane(lid)
        assert lane.geometry is not hw and lane.kind == type(hw).__name__
        assert lane.length_m == pytest.approx(hw.length) and lane.forbidden == bool(hw.forbidden)
        for s in rng.uniform(-2.0, lane.length_m + 2.0, 40):
            r = rng.uniform(-lane.width_m, lane.width_m)
            np.testing.assert_allclose(lane.position(s, r), hw.position(s, r), rtol=0, atol=1e-9)
            assert abs(lane.heading_at(s) - hw.heading_at(s)) <= 1e-9
            q = hw.position(s, r) + rng.normal(0, 1, 2)
            np.testing.assert_allclose(lane.local_coordinates(q), hw.local_coordinates(q), rtol=0, atol=1e-9)


@pytest.mark.parametrize("key", KEYS)
def test_graph_matches_highway_env(networks, key: str) -> None:
    net, road = networks[key]
    for lid, lane in road.lanes.items():
        assert list(road.side_lanes(lid)) == net.side_lanes(lid), lid
        hw = net.get_lane(lid)
        end = hw.position(hw.length, 0.0)
        succ = road.successors(lid)
        roads = {(a, b) for a, b, _ in succ}
        assert roads == {(lid[1], to) for to in net.graph.get(lid[1], {})}, lid
        for a, b in roads:  # any route through the next road
            assert net.next_lane(lid, route=[(a, b, None)], position=end) in succ, (lid, b)
        if roads:  # no route: highway-env's own pick
            assert net.next_lane(lid, route=None, position=end) in succ, lid
        else:
            assert net.next_lane(lid, position=end) == lid
        assert set(road.lane_change_targets(lid)) <= set(road.side_lanes(lid))
        assert not any(road.lanes[j].forbidden for j in road.lane_change_targets(lid))
        one = road.reachable_lanes(lid, 1)
        assert road.reachable_lanes(lid, 0) == {lid}
        assert one == {lid, *road.lane_change_targets(lid), *succ}
        assert one <= road.reachable_lanes(lid, 2)


def test_reachable_lanes_on_the_straight_highway(networks) -> None:
    _, road = networks["highway-v0"]
    assert road.kinds() == {"StraightLane": 4}
    assert road.reachable_lanes(("0", "1", 0), 3) == {("0", "1", i) for i in range(4)}
    assert road.reachable_lanes(("0", "1", 0), 1) == {("0", "1", 0), ("0", "1", 1)}
    with pytest.raises(InvalidInputError, match="depth"):
        road.reachable_lanes(("0", "1", 0), -1)
    with pytest.raises(InvalidInputError, match="lane id"):
        road.successors(("9", "9", 0))


def test_the_road_outlives_the_environment() -> None:
    env = _env("roundabout-v0")
    road = NetworkRoad.from_env(env)
    lid = next(iter(road.lanes))
    before = road.lanes[lid].position(3.0, 1.0)
    env.unwrapped.road.network.graph.clear()
    env.close()
    del env
    np.testing.assert_array_equal(road.lanes[lid].position(3.0, 1.0), before)
    assert road.drivable_outer.area > 0


def test_other_lane_classes_are_refused_by_name() -> None:
    from highway_env.road.lane import StraightLane
    from highway_env.road.road import RoadNetwork

    class BentLane(StraightLane):
        pass

    net = RoadNetwork()
    net.add_lane("a", "b", StraightLane([0, 0], [10, 0]))
    net.add_lane("b", "c", BentLane([10, 0], [20, 0]))
    with pytest.raises(InvalidInputError, match=r"\('b', 'c', 0\).*BentLane"):
        NetworkRoad.from_network(net)
    with pytest.raises(InvalidInputError, match="RoadNetwork"):
        NetworkRoad.from_network(object())


def _violations(road: NetworkRoad, net, rng) -> tuple[int, int]:
    outer = sum(int((~shapely.contains_xy(ln.outer, *_region_points(ln, rng).T)).sum()) for ln in road.lanes.values())
    inner = sum(int((~_inside_by_highway_env(net.get_lane(lid), _ring_points(ln.inner, BOUNDARY_SAMPLES))).sum())
                for lid, ln in road.lanes.items())
    return outer, inner


def test_the_margins_are_needed(monkeypatch) -> None:
    """Without the sagitta (circular) or the interpolation bound (sine) the checks above fail."""
    rng = np.random.default_rng(2)
    env = _env("roundabout-v0")
    net = env.unwrapped.road.network
    assert _violations(NetworkRoad.from_network(net), net, rng) == (0, 0)
    monkeypatch.setattr(lane_polygons, "sagitta_factor", lambda step: 1.0)
    outer_bad, _ = _violations(NetworkRoad.from_network(net), net, rng)
    assert outer_bad > 0
    monkeypatch.undo()
    monkeypatch.setattr(lane_polygons, "sine_margin", lambda lane, step: 0.0)
    _, inner_bad = _violations(NetworkRoad.from_network(net), net, rng)
    assert inner_bad > 0
