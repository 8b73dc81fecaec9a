"""The runtime premise check (rta.spec.premises): each premise reported when the observed state
leaves its prediction, nothing reported when it stays inside."""

from __future__ import annotations

import dataclasses

import numpy as np

from rta import Assumptions, SafetySpec, VehicleState, WorldSet, WorldState
from rta.spec import premises

SPEC, A = SafetySpec(), Assumptions()


def _expect(world: WorldState) -> premises.Expectation:
    return premises.expect(WorldSet.around(world), SPEC, A, 0.5)


def _moved(world: WorldState, i: int, **kw: float) -> WorldState:
    others = list(world.others)
    others[i] = dataclasses.replace(others[i], **kw)
    return WorldState(world.ego, tuple(others), 0.5)  # one period after BASE


BASE = WorldState(
    VehicleState(0.0, 0.0, 0.0, 15.0), (VehicleState(40.0, 0.0, 0.0, 15.0), VehicleState(30.0, 8.0, 0.0, 15.0))
)


AFTER = _moved(_moved(BASE, 0, x_m=47.5), 1, x_m=37.5)  # both kept 15 m/s for 0.5 s


def test_a_consistent_step_reports_nothing() -> None:
    assert premises.check(_expect(BASE), AFTER, SPEC) == ()


def test_each_premise_is_reported() -> None:
    e = _expect(BASE)
    back = premises.check(e, _moved(AFTER, 0, x_m=40.0 - 2.0, speed_mps=-1.0), SPEC)  # no one ahead: no reversal
    assert {v.premise for v in back} == {"longitudinal", "speed"} and all(v.vehicle == 0 for v in back)
    fast = premises.check(e, _moved(AFTER, 0, speed_mps=25.0), SPEC)
    assert [v.premise for v in fast] == ["speed"] and abs(fast[0].amount - (25.0 - 18.0)) < 1e-9
    jump = premises.check(e, _moved(AFTER, 1, y_m=-1.5), SPEC)  # two lanes in 0.5 s
    assert [v.premise for v in jump] == ["band"]
    w = WorldState(BASE.ego, (VehicleState(30.0, 4.0, 0.0, 15.0),))
    cut = premises.check(_expect(w), WorldState(w.ego, (VehicleState(37.5, 1.0, -0.3, 15.0),), 0.5), SPEC)
    # into the ego's lane, directly ahead of it: the corners that entered it and the entry itself
    assert [v.premise for v in cut] == ["footprint", "cut-in"]


def test_a_change_away_from_the_ego_is_declared() -> None:
    """A lane-keeping vehicle that starts a change into a lane the ego is not in: not a violation."""
    w = WorldState(VehicleState(0.0, 0.0, 0.0, 15.0), (VehicleState(40.0, 4.0, 0.0, 15.0),))
    after = WorldState(w.ego, (VehicleState(47.0, 5.5, 0.3, 15.0),), 0.5)
    found = {v.premise for v in premises.check(_expect(w), after, SPEC)}
    assert not found & {"band", "cut-in", "longitudinal", "speed"}


def test_the_footprint_premise_is_one_sided_for_a_starting_change() -> None:
    """A lane-keeping vehicle in lane 1 turned by 0.4 rad with its centre still at the edge of
    its band: toward the free lane 2 that is the start of a change (the leading corners enter
    lane 2, allowed); toward the ego's lane 0 the leading corners leave the predicted occupancy
    (reported); the Table I case (0.235 rad toward a free lane) reports nothing."""
    w = WorldState(VehicleState(0.0, 0.0, 0.0, 15.0), (VehicleState(40.0, 4.0, 0.0, 15.0),))
    e = _expect(w)
    away = premises.check(e, WorldState(w.ego, (VehicleState(47.4, 4.59, 0.4, 15.0),), 0.5), SPEC)
    assert not {v.premise for v in away} & {"footprint", "band"}
    toward = premises.check(e, WorldState(w.ego, (VehicleState(47.4, 3.41, -0.4, 15.0),), 0.5), SPEC)
    fp = [v for v in toward if v.premise == "footprint"]
    assert len(fp) == 1 and fp[0].amount > 0.3  # 2.5 sin 0.4 + cos 0.4 - (2.5 sin 0.2 + 1) = 0.39 m
    table1 = premises.check(e, WorldState(w.ego, (VehicleState(47.3, 4.588, 0.235, 14.64),), 0.5), SPEC)
    assert table1 == ()


def test_start_premises() -> None:
    w = WorldState(VehicleState(0.0, 0.0, 0.0, 15.0), (VehicleState(40.0, 4.0, 0.0, -0.5),
                                                      VehicleState(60.0, 8.0, 0.0, 0.0, crashed=True),
                                                      VehicleState(62.0, 8.0, 0.0, 0.0)))
    got = premises.check_start(w)
    assert [(v.vehicle, v.premise) for v in got] == [(0, "reversing"), (1, "crashed-inside")]
    assert premises.check_start(BASE) == ()


def test_a_changed_vehicle_count_is_reported_and_identities_match_vehicles() -> None:
    """Without identities a changed vehicle count is a reported event (nothing can be matched);
    with them, the same vehicles are compared whatever their order, and a vehicle that appears
    or vanishes is reported."""
    fewer = WorldState(BASE.ego, BASE.others[:1], 0.5)
    assert [v.premise for v in premises.check(_expect(BASE), fewer, SPEC)] == ["count"]
    assert premises.check(None, BASE, SPEC) == ()
    ided = WorldState(BASE.ego, tuple(dataclasses.replace(o, vehicle_id=10 + i) for i, o in enumerate(BASE.others)))
    e = _expect(ided)
    after = tuple(dataclasses.replace(o, vehicle_id=10 + i) for i, o in enumerate(AFTER.others))
    # the road's order changed (highway-env sorts nothing, a spawning scenario may): by identity, consistent
    assert premises.check(e, WorldState(AFTER.ego, after[::-1], 0.5), SPEC) == ()
    # by index the same world would be a jump of 10 m and a lane
    unided = WorldState(AFTER.ego, AFTER.others[::-1], 0.5)
    assert {v.premise for v in premises.check(_expect(BASE), unided, SPEC)} >= {"longitudinal", "band"}
    new = VehicleState(60.0, 4.0, 0.0, 15.0, vehicle_id=99)
    got = premises.check(e, WorldState(AFTER.ego, (after[0], new), 0.5), SPEC)
    assert sorted(v.premise for v in got) == ["appeared", "vanished"]
    assert [v.vehicle for v in got if v.premise == "appeared"] == [1]


def test_an_observation_past_the_prediction_is_reported() -> None:
    """A world observed at a time the prediction does not cover is a reported event."""
    late = WorldState(AFTER.ego, AFTER.others, 3.0)
    assert [v.premise for v in premises.check(_expect(BASE), late, SPEC)] == ["untracked"]
    long = premises.expect(WorldSet.around(BASE), SPEC, A, 0.5, horizon_s=4.0)
    later = WorldState(AFTER.ego, (dataclasses.replace(BASE.others[0], x_m=40.0 + 45.0),
                                   dataclasses.replace(BASE.others[1], x_m=30.0 + 45.0)), 3.0)
    assert premises.check(long, later, SPEC) == ()  # 15 m/s for 3 s


def test_a_cut_in_needs_the_ego_seen_in_that_lane_before_and_after() -> None:
    """A vehicle ahead changes into lane 2 while the ego (seen in lanes 1 and 2: centre 2.9 m
    from lane 2's) moves down into lane 1: MOBIL may have decided once the ego was out of
    sight of lane 2 (the blind-lane rule covers it), so no cut-in; with the ego still seen in
    lane 2 it is one."""
    w = WorldState(VehicleState(0.0, 5.1, 0.0, 15.0), (VehicleState(40.0, 4.0, 0.0, 15.0),))
    e = _expect(w)
    assert e.ego_lanes == frozenset({1, 2})
    changer = VehicleState(47.4, 6.2, 0.3, 15.0)
    left = premises.check(e, WorldState(VehicleState(7.5, 4.3, -0.1, 15.0), (changer,), 0.5), SPEC)
    stayed = premises.check(e, WorldState(VehicleState(7.5, 5.1, 0.0, 15.0), (changer,), 0.5), SPEC)
    assert "cut-in" not in {v.premise for v in left}
    assert [v.premise for v in stayed if v.premise == "cut-in"] == ["cut-in"]


def test_the_prior_bounds_only_vehicles_whose_premises_held() -> None:
    """``premises.prior``: a vehicle consistent with the expectation keeps its predicted
    occupancy as a bound for the next decision (x both sides; y on the sides it may not leave);
    a vehicle the check reports, or one reported since the certificate (``excluded``), gets none."""
    ided = WorldState(BASE.ego, tuple(dataclasses.replace(o, vehicle_id=10 + i) for i, o in enumerate(BASE.others)))
    e = premises.expect(WorldSet.around(ided), SPEC, A, 0.5, horizon_s=4.0)
    after = WorldState(AFTER.ego, tuple(dataclasses.replace(o, vehicle_id=10 + i) for i, o in enumerate(AFTER.others)),
                       0.5)
    pr = premises.prior(e, after, SPEC)
    assert pr is not None and pr.offset_s == 0.5
    # vehicle 0 (lane 0, ahead of the ego in its lane) is bounded: x both sides, y both (lane 1
    # above it is free of the ego, but the band check of a keeper ahead of the ego keeps both)
    assert np.all(np.isfinite(pr.lo[0, :, 0])) and np.all(np.isfinite(pr.hi[0, :, 0]))
    np.testing.assert_array_equal(pr.lo[0, 0], e.prediction.occ_lo[0, 5])
    jumped = WorldState(after.ego, (dataclasses.replace(after.others[0], x_m=60.0), after.others[1]), 0.5)
    pj = premises.prior(e, jumped, SPEC)
    assert pj is not None and np.all(np.isneginf(pj.lo[0])) and np.all(np.isfinite(pj.lo[1, :, 0]))
    px = premises.prior(e, after, SPEC, excluded={11})
    assert px is not None and np.all(np.isneginf(px.lo[1])) and np.all(np.isfinite(px.lo[0, :, 0]))
    lo, hi = pr.clip(0, np.array([0.0, 0.1]), np.full((2, 2), -1e9), np.full((2, 2), 1e9))
    np.testing.assert_array_equal(lo[:, 0], pr.lo[0, :2, 0])

