"""The network model's runtime premise check (rta.spec.network_premises.check): a vehicle inside
its prediction is not reported; one moved off it is, with the kind of what it left."""

from __future__ import annotations

import dataclasses

import rta.highway as rh
from rta.highway.network_world import network_vehicles
from rta.road_network import NetworkRoad
from rta.spec.network_premises import check, expect
from rta.spec.network_prediction import NetworkBounds, predict_on_network_detail


def _world():
    env = rh.make("exit-v0", action="meta", seed=0)
    road = NetworkRoad.from_env(env)
    vs = network_vehicles(env)
    env.close()
    return road, vs


def test_each_kind_is_reported_and_a_vehicle_in_place_is_not() -> None:
    road, vs = _world()
    t = (0.0, 0.5, 1.0)
    exp = expect(vs, road, t, predict_on_network_detail(vs, road, NetworkBounds(), t))
    assert check(exp, vs, elapsed_s=0.2) == ()
    v = vs[0]
    lane = road.lane(v.lane_index)
    s, _ = lane.local_coordinates((v.x_m, v.y_m))
    far = lane.position(s + 200.0, 0.0)
    cases = {
        "longitudinal": dataclasses.replace(v, x_m=float(far[0]), y_m=float(far[1])),
        "lateral": dataclasses.replace(v, y_m=v.y_m + 7.0),
        "crashed": dataclasses.replace(v, y_m=v.y_m + 7.0, crashed=True),
        "lane": dataclasses.replace(v, x_m=v.x_m, y_m=v.y_m + 60.0),
    }
    for kind, w in cases.items():
        got = [x for x in check(exp, [w, *vs[1:]], elapsed_s=0.2) if x.vehicle == v.vehicle_id]
        assert [x.premise for x in got] == [kind], (kind, got)
        assert got[0].amount > 0
    events = check(exp, vs[1:] + [dataclasses.replace(v, vehicle_id=999)], elapsed_s=0.2)
    assert {x.premise for x in events} == {"vanished", "appeared"}
    assert [x.premise for x in check(exp, vs, elapsed_s=1.5)] == ["untracked"]
    assert check(None, vs, elapsed_s=0.2) == ()
