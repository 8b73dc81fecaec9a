"""The collision responsibility rule of the evaluation (``rta.evaluation._ego_caused``), on the
spec's own rules (``rta.spec.safety``: R2 ahead and beside, R3 cut-in; vehicles behind the ego
in a lane it already occupies are responsible; a vehicle that backs or turns into a standing or
lane-keeping ego is responsible).

Each case is a collision of real highway-env vehicles (``rta.highway.env_from_world``: IDM/MOBIL
vehicles, crashed ones standing) driven through the project's closed loop, except where the
geometry is written as world states (the R3 controls, whose collisions an IDM follower would
avoid). The measured misjudgements of the previous rule are (a)-(f).
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
import pytest

from rta import closed_loop
from rta.evaluation import REVERSING_MPS, _ego_caused
from rta.spec import SafetySpec
from rta.world import VehicleState, WorldState

pytest.importorskip("highway_env")

SPEC = SafetySpec()
Command = Callable[[int, WorldState], tuple[float, float]]


def _collide(world: WorldState, command: Command, *, steps: int = 12,
             setup: Callable[[object, list], None] | None = None) -> tuple[list[WorldState], WorldState, WorldState]:
    """Run ``world`` on a Table II road (every other vehicle IDM, lane changes off unless
    ``setup`` turns them on) with the ego driven by ``command`` until the ego crashes: the worlds
    at the earlier decisions, and the worlds before and after the step of the collision."""
    from rta.highway.scenario import env_from_world

    env = env_from_world(world)
    base = env.unwrapped
    others = [v for v in base.road.vehicles if v is not base.vehicle]
    for v in others:
        if hasattr(v, "enable_lane_change"):
            v.enable_lane_change = False
    if setup is not None:
        setup(base, others)
    history: list[WorldState] = []
    try:
        for st in closed_loop.run(env, lambda k, w: (command(k, w), None), steps):
            if st.collided:
                return history, st.world, st.after
            history.append(st.world)
    finally:
        env.close()
    raise AssertionError("the scenario did not end in a collision")


def _hold(_k: int, _w: WorldState) -> tuple[float, float]:
    return 0.0, 0.0


def _change_to(target_y: float, brake_within_m: float = 1.5) -> Command:
    """Steer to the lane centre ``target_y``; brake at 5 m/s² (R4's bound) once within
    ``brake_within_m`` of it, down to a standstill."""
    def cmd(_k: int, w: WorldState) -> tuple[float, float]:
        e = w.ego
        href = float(np.clip(0.5 * (target_y - e.y_m), -0.3, 0.3))
        steer = float(np.clip(href - e.heading_rad, -0.3, 0.3))
        brake = abs(e.y_m - target_y) < brake_within_m and e.speed_mps > 0.3
        return (-5.0 if brake else 0.0), steer
    return cmd


def _nearest_crashed(before: WorldState, after: WorldState) -> int:
    """The previous rule's choice of the vehicle hit."""
    e = before.ego
    crashed = [i for i, o in enumerate(after.others) if o.crashed]
    return min(crashed, key=lambda j: math.hypot(before.others[j].x_m - e.x_m, before.others[j].y_m - e.y_m))


# ---------------------------------------------------------------- R2: ahead of the ego's rear
def test_a_the_ego_rear_ending_an_off_centre_leader_heading_toward_it_is_responsible() -> None:
    """(a) The ego at 15 m/s, a 5 m/s leader 0.5 m off the centre of the ego's lane with its
    heading (-0.068 rad) pointing toward the ego: the leader is in the lane, ahead; R2 makes
    the ego responsible (the previous rule read the heading as a cut-in)."""
    hist, b, a = _collide(WorldState(VehicleState(0.0, 4.0, 0.0, 15.0), (VehicleState(9.0, 4.5, -0.068, 5.0),)),
                          _hold)
    o = b.others[0]
    assert o.heading_rad == -0.068 and o.y_m - b.ego.y_m == 0.5  # the geometry of the measured case
    assert _ego_caused(b, a) == (True, 0)


def test_b_the_moving_ego_rear_ending_a_leader_that_idm_reverses_is_responsible() -> None:
    """(b) An IDM leader standing 5.05 m (centres) behind a crashed car backs up (IDM below its
    jam distance); the ego at 15 m/s runs into it. Reversing is inside the declared model, so R2
    applies: the ego is responsible (the previous rule cleared any vehicle with speed < 0)."""
    w = WorldState(VehicleState(75.0, 4.0, 0.0, 15.0),
                   (VehicleState(94.95, 4.0, 0.0, 0.0), VehicleState(100.0, 4.0, 0.0, 0.0, crashed=True)))
    hist, b, a = _collide(w, _hold)
    assert b.others[0].speed_mps < -REVERSING_MPS and b.ego.speed_mps > 1.0  # it does reverse; the ego drives
    assert _ego_caused(b, a) == (True, 0)


def test_c_the_vehicle_hit_is_the_one_touched_not_the_nearest_crashed_one() -> None:
    """(c) The ego rear-ends a standing leader 7 m ahead (centres) while a crashed bystander
    stands 6.4 m behind-left of it: the vehicle hit is the newly crashed one in footprint
    contact, the leader (the previous rule took the nearest crashed vehicle, the bystander,
    and cleared the ego because it was behind)."""
    w = WorldState(VehicleState(0.0, 4.0, 0.0, 10.0),
                   (VehicleState(7.0, 4.0, 0.0, 0.0), VehicleState(-5.0, 8.0, 0.0, 0.0, crashed=True)))
    hist, b, a = _collide(w, _hold)
    assert _nearest_crashed(b, a) == 1 and math.isclose(math.hypot(-5.0, 4.0), 6.40, abs_tol=0.01)
    assert a.ego.gap_m(a.others[0]) < 1e-6 < a.ego.gap_m(a.others[1])
    assert _ego_caused(b, a) == (True, 0)


def test_e_a_leader_backing_into_the_standing_ego_is_responsible() -> None:
    """(e) The ego brakes from 0.7 m/s to a stop in one period (the monitor's ``a = -v / dt``);
    its speed then reads -1.7e-16 m/s, a float that should be 0. An IDM leader standing within
    its jam distance of a crashed car backs into it: the leader is responsible (the previous
    rule's sign test read the ego as moving backwards)."""
    w = WorldState(VehicleState(0.0, 4.0, 0.0, 0.7),
                   (VehicleState(6.5, 4.0, 0.0, 0.0), VehicleState(11.55, 4.0, 0.0, 0.0, crashed=True)))
    hist, b, a = _collide(w, lambda k, w: (-w.ego.speed_mps / 0.5, 0.0) if k == 0 else (0.0, 0.0))
    assert -REVERSING_MPS < b.ego.speed_mps < 0.0  # the measured reading: negative, by rounding
    assert b.others[0].speed_mps < -REVERSING_MPS
    assert _ego_caused(b, a) == (False, 0)


def test_the_ego_moving_backwards_into_a_vehicle_behind_is_responsible() -> None:
    """The control of (e): the ego commanding -5 m/s² at a standstill backs up (highway-env's
    speed clip allows it, by 0.4 m) into a crashed car standing 0.15 m behind it: the ego is responsible."""
    w = WorldState(VehicleState(0.0, 4.0, 0.0, 0.0), (VehicleState(-5.15, 4.0, 0.0, 0.0, crashed=True),))
    hist, b, a = _collide(w, lambda k, w: (-5.0, 0.0))
    assert min(b.ego.speed_mps, a.ego.speed_mps) < -REVERSING_MPS
    assert _ego_caused(b, a) == (True, 0)


def test_f_a_vehicle_turning_into_the_lane_keeping_ego_within_the_period_is_responsible() -> None:
    """(f) A vehicle level with the ego in the next lane, lane-keeping at the decision (heading
    0, its footprint outside the ego's lane), turns into the ego within the period (MOBIL's
    target set to the ego's lane): it moved laterally into the lane-keeping ego, which is not
    responsible (the previous rule judged the other's heading at the decision before)."""
    def turn(base, others):
        others[0].target_lane_index = base.vehicle.lane_index

    w = WorldState(VehicleState(0.0, 4.0, 0.0, 15.0), (VehicleState(0.0, 0.5, 0.0, 15.0),))
    hist, b, a = _collide(w, _hold, setup=turn)
    assert not hist and b.others[0].heading_rad == 0.0  # it collided within the first period
    assert _ego_caused(b, a) == (False, 0)


def test_the_ego_turning_into_a_lane_keeping_vehicle_beside_it_is_responsible() -> None:
    """The control of (f): the ego steers into the next lane while a lane-keeping vehicle drives
    level with it there: the ego left its lane band into it, R2."""
    w = WorldState(VehicleState(0.0, 4.0, 0.0, 15.0), (VehicleState(0.0, 0.0, 0.0, 15.0),))
    hist, b, a = _collide(w, lambda k, w: (0.0, -0.3))
    assert _ego_caused(b, a, history=hist) == (True, 0)


# ---------------------------------------------------------------- R3: behind the ego's rear
def test_d_a_cut_in_far_inside_the_followers_rss_gap_is_the_egos_fault() -> None:
    """(d) The ego (12 m/s) changes into the lane of a 20 m/s IDM follower 9 m behind it and
    brakes at 5 m/s² (R4's bound); it is rear-ended two periods later. At the entry the follower
    needed ``SafetySpec.follower_gap_required_m`` (35.6 m): the ego is responsible by R3, judged
    at the decision before the entry, which lies before the collision's step (``history``)."""
    w = WorldState(VehicleState(0.0, 0.0, 0.0, 12.0), (VehicleState(-14.0, 4.0, 0.0, 20.0),))
    hist, b, a = _collide(w, _change_to(4.0))
    s0 = hist[0]
    assert 1 not in SPEC.lanes_covered(*_y(s0.ego)) and all(1 in SPEC.lanes_covered(*_y(s.ego)) for s in hist[1:] + [b])
    gap = (s0.ego.x_m - 2.5) - (s0.others[0].x_m + 2.5)
    assert gap == 9.0 and gap < SPEC.follower_gap_required_m(20.0, 12.0)
    assert b.others[0].x_m + 2.5 <= b.ego.x_m - 2.5  # behind at the decision before the collision
    assert _ego_caused(b, a, history=hist) == (True, 0)
    # without the earlier decisions the entry is not seen: the lane counts as occupied
    assert _ego_caused(b, a) == (False, 0)


def _y(v: VehicleState) -> tuple[float, float]:
    ys = v.corners()[:, 1]
    return float(ys.min()), float(ys.max())


def _pair(e0: VehicleState, f0: VehicleState, e1: VehicleState, f1: VehicleState) -> tuple[WorldState, WorldState]:
    return WorldState(e0, (f0,)), WorldState(e1, (f1,), time_s=0.5)


def test_an_entry_within_the_step_is_judged_at_the_decision_before() -> None:
    """R3 with the entry inside the collision's step: judged at ``before``. The ego's footprint
    outside lane 1 at the decision, inside after it, touched by the follower: 3 m behind at
    20 m/s is inside the RSS gap (ego-caused); the same entry with the follower 40 m behind at
    the ego's speed has the gap (10 m needed): the follower is responsible."""
    e0, e1 = VehicleState(0.0, 0.2, 0.2, 20.0), VehicleState(10.0, 2.0, 0.0, 20.0, crashed=True)
    b, a = _pair(e0, VehicleState(-8.0, 4.0, 0.0, 20.0), e1, VehicleState(5.0, 4.0, 0.0, 20.0, crashed=True))
    assert 1 not in SPEC.lanes_covered(*_y(e0)) and a.ego.gap_m(a.others[0]) < 1e-9
    assert _ego_caused(b, a) == (True, 0)
    b, a = _pair(e0, VehicleState(-45.0, 4.0, 0.0, 20.0), e1, VehicleState(5.0, 4.0, 0.0, 20.0, crashed=True))
    assert SPEC.follower_gap_required_m(20.0, 20.0) == 10.0
    assert _ego_caused(b, a) == (False, 0)


def test_followers_in_a_lane_the_ego_occupies_or_changing_into_it_are_responsible() -> None:
    """Vehicles behind the ego in a lane it already occupies are responsible, and so is one that
    changes into the ego's lane behind it (it was not in the lane at the ego's entry)."""
    b, a = _pair(VehicleState(0.0, 4.0, 0.0, 5.0), VehicleState(-8.0, 4.0, 0.0, 20.0),
                 VehicleState(2.5, 4.0, 0.0, 5.0, crashed=True), VehicleState(-2.5, 4.0, 0.0, 18.0, crashed=True))
    assert _ego_caused(b, a) == (False, 0)
    # the ego entered lane 1 a period earlier, safely: 60 m ahead of a 20 m/s follower in it
    entry = WorldState(VehicleState(-20.0, 0.5, 0.2, 15.0), (VehicleState(-80.0, 4.0, 0.0, 20.0),))
    assert _ego_caused(b, a, history=[entry]) == (False, 0)
    # the follower was in lane 2 at the ego's entry and changed into lane 1 behind it
    entry = WorldState(VehicleState(-20.0, 0.5, 0.2, 15.0), (VehicleState(-30.0, 8.0, 0.0, 20.0),))
    assert _ego_caused(b, a, history=[entry]) == (False, 0)
    # the same entry 10 m ahead of the follower in lane 1 is a cut-in
    entry = WorldState(VehicleState(-20.0, 0.5, 0.2, 15.0), (VehicleState(-35.0, 4.0, 0.0, 20.0),))
    assert _ego_caused(b, a, history=[entry]) == (True, 0)
