"""Conformance: the declared model of the other vehicles (``rta.Assumptions`` and the
prediction built on it, ``rta.spec.prediction.predict_others``) against highway-env's *own*
vehicles — IDMVehicle with MOBIL and crashed Vehicles, stepped by highway-env's road exactly
as ``AbstractEnv._simulate`` does (``road.act(); road.step(0.1)``) — in generated situations:
standing and crashed vehicles ahead, queues that reverse, lane changes at 1-20 m/s, changes
aborted or decided again past the midline. One test per premise; each is killed when its
bound is tightened by 10 % (``python -m tests.mutation``).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st

from reach.occupancy import motion_direction_max_rad
from rta import Assumptions, SafetySpec
from rta.highway import make_env
from rta.highway.adapter import world_from_env
from rta.spec.prediction import predict_others
from rta.world import WorldSet

highway_env = pytest.importorskip("highway_env")
from highway_env.vehicle.behavior import IDMVehicle  # noqa: E402
from highway_env.vehicle.kinematics import Vehicle  # noqa: E402

A = Assumptions()
SPEC = SafetySpec()
DT = 0.1
SLOW = settings(max_examples=12, deadline=None, suppress_health_check=[HealthCheck.too_slow])


def _road():
    """An empty Table II road; the ego parked far behind (it takes no part)."""
    env = make_env(1.0, seed=0, vehicles_count=0, safe_initial_state=False)
    base = env.unwrapped
    base.vehicle.position = np.array([-5000.0, 8.0])
    base.vehicle.speed = 0.0
    base.vehicle.on_state_update()
    return env, base.road


def _idm(road, x, y, v, target_speed=15.0, lane_change=False):
    iv = IDMVehicle(road, [x, y], 0.0, v, target_speed=target_speed)
    iv.enable_lane_change = lane_change
    road.vehicles.append(iv)
    return iv


def _standing(road, x, y, crashed=True, speed=0.0):
    v = Vehicle(road, [x, y], 0.0, speed)
    v.crashed = crashed
    road.vehicles.append(v)
    return v


def _simulate(env, road, seconds, hook=None):
    """World states at every sub-step (index 0 = now)."""
    worlds = [world_from_env(env)]
    for k in range(int(round(seconds / DT))):
        if hook is not None:
            hook(k)
        road.act()
        road.step(DT)
        worlds.append(world_from_env(env))
    return worlds


def _check_contained(worlds, horizon_s=2.0, every=5, vehicles=None, lateral=True):
    """From every decision time (every 5 sub-steps), the prediction contains what highway-env
    did over the horizon: centre box, speed range. Returns the largest use of the x lower bound."""
    H = int(round(horizon_s / DT))
    times = DT * np.arange(H + 1)
    for k in range(0, len(worlds) - H, every):
        w = worlds[k]
        pred = predict_others(WorldSet.around(w), SPEC, A, times)
        idx = range(len(w.others)) if vehicles is None else vehicles
        for j in range(H + 1):
            for i in idx:
                o = worlds[k + j].others[i]
                lo, hi = pred.centre_lo[i, j], pred.centre_hi[i, j]
                where = f"decision at sub-step {k}, +{j} sub-steps, vehicle {i}"
                assert lo[0] - 1e-9 <= o.x_m <= hi[0] + 1e-9, f"x {o.x_m} not in [{lo[0]}, {hi[0]}] ({where})"
                if lateral:
                    assert lo[1] - 1e-9 <= o.y_m <= hi[1] + 1e-9, f"y {o.y_m} not in [{lo[1]}, {hi[1]}] ({where})"
                assert pred.speed_lo[i, j] - 1e-9 <= o.speed_mps <= pred.speed_hi[i, j] + 1e-9, (
                    f"speed {o.speed_mps} not in [{pred.speed_lo[i, j]}, {pred.speed_hi[i, j]}] ({where})")


def _kin_lo(x0, v0, t):
    ts = v0 / -A.accel_min_mps2
    return x0 + np.where(t <= ts, v0 * t + 0.5 * A.accel_min_mps2 * t * t, v0 * ts + 0.5 * A.accel_min_mps2 * ts * ts)


# ---------------------------------------------------------------- premise: reversing (IDM)
@pytest.mark.parametrize("gap_m", [5.05, 5.5, 7.0, 9.0, 15.0, 25.0])
@pytest.mark.parametrize("speed_mps", [0.0, 5.0, 10.0, 15.0, 20.0])
def test_idm_reversal_speed_and_chain_gap(gap_m: float, speed_mps: float) -> None:
    """An IDM vehicle behind a standing, crashed one (centres ``gap_m`` apart): highway-env's IDM
    backs up when it stands within its jam distance (MIN_SPEED is -40). Its speed stays above
    ``-reverse_speed_max_mps``, and wherever it is below its kinematic bound (braking at
    ``accel_min``, no reversal) its centre is within ``chain_gap_max_m`` of the lowest position
    of the vehicle ahead. Worst measured: -2.82 m/s (gap 5.05 m at rest), 11.48 m."""
    env, road = _road()
    _standing(road, 200.0, 4.0)
    _idm(road, 200.0 - gap_m, 4.0, speed_mps)
    worlds = _simulate(env, road, 15.0)
    x = np.array([w.others[1].x_m for w in worlds])
    v = np.array([w.others[1].speed_mps for w in worlds])
    t = DT * np.arange(len(worlds))
    assert v.min() >= -A.reverse_speed_max_mps
    below = x < _kin_lo(x[0], speed_mps, t) - 1e-9
    if below.any():
        assert (200.0 - x[below]).max() <= A.chain_gap_max_m
    env.close()


@given(st.lists(st.tuples(st.floats(5.05, 12.0), st.floats(0.0, 8.0)), min_size=2, max_size=4),
       st.booleans())
@example([(6.89, 4.45), (7.54, 0.0), (10.92, 4.95), (6.42, 0.0)], True)
@example([(5.05, 0.0), (5.05, 0.0), (5.25, 0.0)], False)  # the fastest reversal found: -3.35 m/s
@example([(8.0, 8.0), (6.0, 8.0)], False)  # the largest push found: 0.057 m beyond touching
@SLOW
def test_reversing_queues_stay_in_the_prediction(cars: list[tuple[float, float]], crashed_head: bool) -> None:
    """A queue of IDM vehicles behind a standing vehicle (crashed or not), each at a drawn gap
    and speed: every vehicle's centre and speed stay in ``predict_others``' boxes from every
    decision over 2 s (the chain bound, reversal and rear-end crashes included)."""
    env, road = _road()
    _standing(road, 200.0, 4.0, crashed=crashed_head)
    x = 200.0
    for gap, v in cars:
        x -= gap
        _idm(road, x, 4.0, v)
    _check_contained(_simulate(env, road, 10.0))
    env.close()


# ---------------------------------------------------------------- premise: crashed vehicles
@given(st.floats(-3.0, 20.0), st.floats(-0.3, 0.3))
@example(20.0, 0.0)
@SLOW
def test_crashed_vehicles_stay_in_the_prediction(speed_mps: float, heading_rad: float) -> None:
    """A crashed vehicle moving at ``speed_mps`` (highway-env: ``a = -v``, steering 0): it stays in
    its predicted box (at most ``v0 * min(t, 1 s)`` along its heading) — far below the
    ``accel_min`` braking bound at speed (-14.4 m/s² at 14.4 m/s)."""
    env, road = _road()
    v = _standing(road, 100.0, 4.0, crashed=True, speed=speed_mps)
    v.heading = heading_rad
    _check_contained(_simulate(env, road, 4.0))
    env.close()


@pytest.mark.parametrize("leader_gap_m", [5.05, 5.5, 6.0, 7.0])
@pytest.mark.parametrize("behind_m", [5.0, 5.5, 6.5, 8.0])
def test_a_crashed_vehicle_pushed_back_by_a_reversing_leader(leader_gap_m: float, behind_m: float) -> None:
    """A crashed, standing vehicle ``behind_m`` (centres) behind an IDM vehicle at rest within its
    minimum gap of a standing vehicle ahead: the IDM vehicle reverses into the crashed one and
    pushes it back (one impact). The crashed vehicle's lower x bound is the vehicle ahead's
    lowest position less touching and one impact (not the chain gap of a driving vehicle);
    everyone stays in the prediction."""
    env, road = _road()
    _standing(road, 100.0 + behind_m + leader_gap_m, 4.0, crashed=True)
    _idm(road, 100.0 + behind_m, 4.0, 0.0, target_speed=15.0)
    crashed = _standing(road, 100.0, 4.0, crashed=True)
    worlds = _simulate(env, road, 6.0)
    _check_contained(worlds)
    pushed = 100.0 - min(w.others[2].x_m for w in worlds)
    assert pushed > 0.1 and crashed.crashed  # the leader did reverse into it and push it back (0.16-1.44 m)
    # the premise as measured: at most to touching the leader's lowest position so far (the
    # impact term has slack: 0 m measured of the 0.18 m allowed)
    lowest = np.minimum.accumulate([w.others[1].x_m for w in worlds])
    assert all(w.others[2].x_m >= min(100.0, lowest[k] - 5.0) - 1e-9 for k, w in enumerate(worlds))
    env.close()


@pytest.mark.parametrize("speed_mps", [8.0, 12.0, 15.0, 20.0])
@pytest.mark.parametrize("gap_m", [12.0, 20.0, 30.0])
def test_rear_end_crash_stays_in_the_prediction(speed_mps: float, gap_m: float) -> None:
    """An IDM vehicle that cannot stop before a standing one (it brakes at 6 m/s²): it crashes
    into it; both stay in the prediction from every decision in x and speed (the chain bound for
    the one behind, the impact push for the one ahead). highway-env's impact is the minimum
    translation vector, lateral once the overlap is deeper than the width: the measured lateral
    shift (up to half a width, 1 m) is *not* in the model — a premise the runtime check
    reports as "band" (docs/assumptions.md)."""
    env, road = _road()
    _standing(road, 100.0, 4.0, crashed=False)
    _idm(road, 100.0 - gap_m, 4.0, speed_mps, target_speed=speed_mps)
    worlds = _simulate(env, road, 6.0)
    _check_contained(worlds, lateral=False)
    assert max(abs(o.y_m - 4.0) for w in worlds for o in w.others) <= 1.0 + 1e-9
    env.close()


# ---------------------------------------------------------------- premise: slip
@pytest.mark.parametrize("speed_mps", [1.0, 2.0, 3.0, 5.0, 8.0, 10.0, 12.5, 15.0, 20.0])
def test_motion_direction_bound_holds_for_lane_changes(speed_mps: float) -> None:
    """highway-env moves a vehicle along ``heading + beta``: over a lane change to each side, an
    abort half-way and a new decision past the midline, ``|heading + beta|`` stays within
    ``motion_direction_max_rad`` from the heading at the start and the lowest speed so far
    (1.47 rad measured at 1 m/s)."""
    b = A.bounds_for((0.0, 8.0), True, 5.0, 2.0)
    for plan in ("left", "right", "abort", "again"):
        env, road = _road()
        y0 = 4.0
        iv = _idm(road, 0.0, y0, speed_mps, target_speed=speed_mps)
        iv.target_lane_index = ("0", "1", 2 if plan in ("left", "again") else 0)
        worst = 0.0
        v_low = speed_mps
        for k in range(100):
            if plan == "abort" and k == 6:
                iv.target_lane_index = ("0", "1", 1)
            if plan == "again" and iv.lane_index[2] == 2 and iv.target_lane_index[2] == 2 and k < 40:
                iv.target_lane_index = ("0", "1", 1)  # decided again, back toward the middle
            road.act()
            beta = math.atan(math.tan(iv.action["steering"]) / 2)
            direction = abs(iv.heading + beta)
            v_low = min(v_low, max(iv.speed, 0.0))
            bound = float(motion_direction_max_rad(v_low, b, heading_now_rad=0.0))
            assert direction <= bound + 1e-12, f"{plan} at {speed_mps} m/s, sub-step {k}: {direction} > {bound}"
            worst = max(worst, direction)
            road.step(DT)
        env.close()


@pytest.mark.parametrize("speed_mps", [2.0, 8.0, 15.0])
def test_steering_offset_premise(speed_mps: float) -> None:
    """The lateral offset ``steering_control`` steers against (the direction bound's
    ``lateral_offset_max_m``): a lane-keeping vehicle at the edge of its band (0.6 m off) that
    starts a change away: 4.6 m, one lane width and the tolerance; a changing one that, just
    past the midline, decides again for the next lane: up to 6 m, 1.5 lane widths."""
    for y0, first, again in ((4.6, 0, False), (3.4, 2, False), (0.0, 1, True), (8.0, 1, True)):
        env, road = _road()
        iv = _idm(road, 0.0, y0, speed_mps, target_speed=speed_mps)
        iv.target_lane_index = ("0", "1", first)
        decided_again = False
        for _ in range(80):
            if again and not decided_again and iv.lane_index[2] == first:
                iv.target_lane_index = ("0", "1", 2 if y0 == 0.0 else 0)
                decided_again = True
            w = world_from_env(env)
            o = w.others[0]
            _, changing = SPEC.y_band(o, A)
            b = A.bounds_for((0.0, 8.0), changing, 5.0, 2.0)
            offset = abs(o.y_m - 4.0 * iv.target_lane_index[2])
            assert offset <= b.lateral_offset_max_m + 1e-9, (y0, first, speed_mps, offset, changing)
            road.act()
            road.step(DT)
        env.close()


@given(st.floats(1.0, 20.0), st.sampled_from([0, 2]), st.integers(0, 9), st.sampled_from(["keep", "abort", "again"]))
@example(1.0, 2, 0, "keep")
@example(4.0, 0, 3, "abort")
@SLOW
def test_lane_changes_stay_in_the_prediction(speed_mps: float, target: int, phase: int, plan: str) -> None:
    """A lane change from the middle lane at 1-20 m/s, started at a drawn MOBIL phase, kept,
    aborted when half-way (MOBIL's abort rule sets the target back) or decided again past the
    midline: from every decision at which the vehicle is taken as changing lanes, its centre
    stays in the predicted box (slip-aware x bound, the band of both bracketing lanes)."""
    env, road = _road()
    iv = _idm(road, 0.0, 4.0, speed_mps, target_speed=speed_mps)

    def hook(k: int) -> None:
        if k == phase:
            iv.target_lane_index = ("0", "1", target)
        if plan == "abort" and abs(iv.position[1] - 4.0) > 1.5 and iv.target_lane_index[2] == target:
            iv.target_lane_index = ("0", "1", 1)
        if plan == "again" and iv.lane_index[2] == target and iv.target_lane_index[2] == target:
            iv.target_lane_index = ("0", "1", 1)

    worlds = _simulate(env, road, 8.0, hook)
    H = 10
    times = DT * np.arange(H + 1)
    for k in range(phase + 1, len(worlds) - H, 5):
        w = worlds[k]
        pred = predict_others(WorldSet.around(w), SPEC, A, times)
        if not pred.changing[0]:
            continue
        for j in range(H + 1):
            o = worlds[k + j].others[0]
            assert pred.centre_lo[0, j, 0] - 1e-9 <= o.x_m <= pred.centre_hi[0, j, 0] + 1e-9, (k, j, o)
            assert pred.centre_lo[0, j, 1] - 1e-9 <= o.y_m <= pred.centre_hi[0, j, 1] + 1e-9, (k, j, o)
    env.close()


@given(st.floats(1.0, 20.0), st.floats(-0.59, 0.59), st.sampled_from([0, 2]), st.integers(0, 9),
       st.sampled_from(["keep", "abort"]))
@example(15.0, 0.59, 2, 0, "keep")  # the Table I case: heading 0.235 rad with the centre still in its band
@example(2.0, -0.59, 2, 4, "abort")
@example(20.0, -0.59, 0, 0, "keep")
@SLOW
def test_a_keeper_starting_a_change_keeps_its_trailing_side(speed_mps: float, offset_m: float, target: int,
                                                             phase: int, plan: str) -> None:
    """A lane-keeping vehicle (anywhere in its band) that starts a change at a drawn MOBIL phase,
    kept or aborted half-way: from every decision at which it is taken as lane-keeping, its
    footprint stays in the predicted occupancy in x and on the side away from the lane it
    changes into (its rear axle moves along its heading, so the trailing corners do not swing
    out beyond the pad of the lane-keeping heading bound). The side toward the target lane is
    the band premise's (a lane the ego does not occupy, or the cut-in rule)."""
    env, road = _road()
    iv = _idm(road, 0.0, 4.0 + offset_m, speed_mps, target_speed=speed_mps)

    def hook(k: int) -> None:
        if k == phase:
            iv.target_lane_index = ("0", "1", target)
        if plan == "abort" and abs(iv.position[1] - 4.0) > 1.5 and iv.target_lane_index[2] == target:
            iv.target_lane_index = ("0", "1", 1)

    worlds = _simulate(env, road, 6.0, hook)
    H = 20
    times = DT * np.arange(H + 1)
    checked = 0
    for k in range(0, len(worlds) - H, 5):
        w = worlds[k]
        pred = predict_others(WorldSet.around(w), SPEC, A, times)
        if pred.changing[0]:
            continue
        for j in range(H + 1):
            c = worlds[k + j].others[0].corners()
            lo, hi = pred.occ_lo[0, j], pred.occ_hi[0, j]
            where = (k, j, speed_mps, offset_m, target, phase, plan)
            assert lo[0] - 1e-9 <= c[:, 0].min() and c[:, 0].max() <= hi[0] + 1e-9, where
            if target == 2:
                assert c[:, 1].min() >= lo[1] - 1e-9, (c[:, 1].min(), lo[1], where)
            else:
                assert c[:, 1].max() <= hi[1] + 1e-9, (c[:, 1].max(), hi[1], where)
            checked += 1
    assert checked > 0
    env.close()


# ---------------------------------------------------------------- not in the model: cut-in ahead of a standing ego
_CUT_IN_MIN_M = 10.0 * math.sqrt(3.0 / 5.0)  # IDM's d* = 10 m at a standstill, MOBIL's -2 m/s² limit
_CUT_IN_MAX_EGO_MPS = 0.01 * (5.0 / 3.0) ** (1.0 / 4.0)  # the ego's free IDM term (target 0) at delta = 4


def _cut_in_scene(ego_speed_mps: float, ahead_m: float, speed_mps: float = 5.0):
    """The ego in lane 1 at ``ego_speed_mps`` (no command: its speed stays), an IDM vehicle with
    lane changes on in lane 0 ``ahead_m`` ahead of it (centres) at ``speed_mps`` (MOBIL changes
    only a vehicle moving at 1 m/s or more), a crashed vehicle 15 m ahead of that one (IDM brakes
    it, lane 1 would let it accelerate: MOBIL's incentive), so MOBIL's safety criterion for the
    ego decides."""
    env, road = _road()
    base = env.unwrapped
    base.vehicle.position = np.array([100.0, 4.0])
    base.vehicle.speed = ego_speed_mps
    base.vehicle.on_state_update()
    iv = _idm(road, 100.0 + ahead_m, 0.0, speed_mps, lane_change=True)
    _standing(road, 100.0 + ahead_m + 15.0, 0.0)
    return env, road, base.vehicle, iv


@pytest.mark.parametrize("ego_speed_mps", [0.0, 0.005, _CUT_IN_MAX_EGO_MPS * 0.999, _CUT_IN_MAX_EGO_MPS * 1.001, 0.5,
                                           3.0])
@pytest.mark.parametrize("ahead_m", [_CUT_IN_MIN_M - 0.05, _CUT_IN_MIN_M + 0.05, 12.0, 30.0, 100.0])
def test_mobil_lets_a_vehicle_in_ahead_of_the_ego_only_at_a_standstill_and_from_7_75_m(ego_speed_mps: float,
                                                                                         ahead_m: float) -> None:
    """highway-env's MOBIL (``IDMVehicle.mobil``) with the ego as the new follower: the ego has no
    target speed, so IDM's free term for it is ``3 (1 - (v / 0.01)^4)``, and the change is safe
    for it iff that minus ``3 (d* / d)²`` is at least -2 m/s² (``d*``: IDM's desired gap, 10 m at
    a standstill; ``d``: the centre distance). So no vehicle changes in directly ahead of an ego
    moving at 0.0114 m/s or more, at any distance, and ahead of a standing one only from
    ``10 sqrt(3/5) = 7.75 m``. The declared model lets none in directly ahead of the ego
    (``docs/assumptions.md``: the standing case is a known gap, reported at run time)."""
    env, road, ego, iv = _cut_in_scene(ego_speed_mps, ahead_m)
    v, dv = ego_speed_mps, ego_speed_mps - 5.0
    d_star = IDMVehicle.DISTANCE_WANTED + v * IDMVehicle.TIME_WANTED + v * dv / (2 * math.sqrt(15.0))
    predicted = 3.0 * (1 - (v / 0.01) ** 4) - 3.0 * (d_star / ahead_m) ** 2 >= -2.0
    assert iv.mobil(("0", "1", 1)) == predicted, (ego_speed_mps, ahead_m)
    if ego_speed_mps >= _CUT_IN_MAX_EGO_MPS or ahead_m < _CUT_IN_MIN_M:
        assert not predicted
    if ego_speed_mps == 0.0 and ahead_m >= _CUT_IN_MIN_M:
        assert predicted
    env.close()


def _reported_while_running(env, road, sub_steps: int, vehicle: int, after_act) -> set[str]:
    """Run highway-env's road for ``sub_steps`` with the runtime premise check at every decision
    (every 5 sub-steps: ``premises.expect`` then ``premises.check``, as the monitor does);
    ``after_act(k)`` runs between ``road.act()`` and ``road.step``. The premises reported for
    ``vehicle``."""
    from rta.spec import premises

    expected = None
    reports: set[str] = set()
    for k in range(sub_steps):
        if k % 5 == 0:
            w = world_from_env(env)
            reports |= {v.premise for v in premises.check(expected, w, SPEC) if v.vehicle == vehicle}
            expected = premises.expect(WorldSet.around(w), SPEC, A, 0.5)
        road.act()
        after_act(k)
        road.step(DT)
    return reports


def test_a_cut_in_ahead_of_a_standing_ego_is_reported() -> None:
    """The scene run by highway-env's road, the vehicle at 12 m/s from 3 m ahead of the standing
    ego: it decides to change in front of it at its first MOBIL decision, 8.4 m ahead (at least
    7.75 m), and the runtime premise check reports it entering the ego's lane at the next
    decision (``"cut-in"``): outside the model, never silent. (A slower vehicle, at 5 m/s, turns
    visibly within the period and stays inside the lane-keeping prediction until the next
    decision takes it as changing — then the model covers it and nothing is reported.)"""
    env, road, ego, iv = _cut_in_scene(0.0, 3.0, speed_mps=12.0)
    decided: list[float] = []

    def note(k: int) -> None:
        if not decided and iv.target_lane_index[2] == 1:
            decided.append(float(iv.position[0] - ego.position[0]))

    reports = _reported_while_running(env, road, 40, 0, note)
    decided_at = decided[0] if decided else None
    assert ego.speed == 0.0
    assert decided_at is not None and decided_at >= _CUT_IN_MIN_M, decided_at
    assert "cut-in" in reports, reports
    env.close()


def test_a_cut_in_behind_a_vehicle_leaving_the_egos_lane_lands_directly_ahead_of_the_moving_ego() -> None:
    """The second way a vehicle ends up directly ahead of the ego, the ego moving (5 m/s): MOBIL's
    new follower is the nearest vehicle behind in the target lane by ``on_lane(margin=1)`` at the
    deciding instant — here a vehicle W changing out of the ego's lane, still within 3 m of its
    centre — so the change is judged against W's braking, not the ego's; once W has gone, the
    cutter C is directly ahead of the ego. Not in the declared model (``docs/assumptions.md``); the
    runtime check reports it (``"cut-in"``)."""
    env, road = _road()
    ego = env.unwrapped.vehicle
    ego.position = np.array([100.0, 4.0])
    ego.speed = 5.0
    ego.on_state_update()
    w_ = _idm(road, 115.0, 4.0, 5.0, target_speed=5.0)
    w_.target_lane_index = ("0", "1", 2)  # W leaves the ego's lane for lane 2
    c_ = _idm(road, 131.0, 0.0, 12.0, lane_change=True)
    c_.timer = 0.95  # its first MOBIL decision within the first sub-steps
    _standing(road, 146.0, 0.0)  # the incentive to leave lane 0
    followers: list[object] = []

    def note(k: int) -> None:
        if not followers and c_.target_lane_index[2] == 1:
            followers.append(road.neighbour_vehicles(c_, ("0", "1", 1))[1])

    reports = _reported_while_running(env, road, 50, 1, note)
    follower = followers[0] if followers else None
    assert follower is w_, "MOBIL should have judged the change against W, the vehicle leaving"
    assert abs(c_.position[1] - 4.0) < A.lane_tolerance_m and abs(w_.position[1] - 8.0) < A.lane_tolerance_m
    assert c_.position[0] > ego.position[0] and not ego.crashed and ego.speed == 5.0
    assert "cut-in" in reports, reports
    env.close()


# ---------------------------------------------------------------- premise: the ego
def test_the_ego_never_reverses_under_the_shield() -> None:
    """An AC that brakes at -5 m/s² forever: highway-env's speed clip would move the ego backwards
    at a standstill (0.5 m/s); the monitor limits braking to the stop, so its speed stays >= 0."""
    from rta import ConstantController, OrcaDrive
    from rta.highway.shield import SimplexShield

    env = make_env(1.0, seed=1)
    sh = SimplexShield(env, baseline=OrcaDrive(), advanced=ConstantController("brake", -5.0), horizon_periods=1)
    sh.reset(seed=1)
    for _ in range(16):
        sh.step(None)
        assert env.unwrapped.vehicle.speed >= -1e-12
    env.close()


# ---------------------------------------------------------------- the shield on these premises
def _shield_episode(world, steps=24):
    from rta import DUMMY_SLOW, OrcaDrive
    from rta.highway.scenario import env_from_world
    from rta.highway.shield import SimplexShield

    env = env_from_world(world)
    sh = SimplexShield(env, baseline=OrcaDrive(), advanced=DUMMY_SLOW, horizon_periods=1)
    infos = []
    for _ in range(steps):
        infos.append(sh.step(None)[4])
        assert not env.unwrapped.vehicle.crashed, infos[-1]["rta"]
    others = [v for v in env.unwrapped.road.vehicles if v is not env.unwrapped.vehicle]
    env.close()
    return infos, others


def test_reversing_leader_is_avoided() -> None:
    """The reproduction of the reversing leader: the ego at 15 m/s, an IDM leader 30 m ahead at
    15 m/s, crashed vehicles standing in all three lanes at 55 m. The leader stops 0.5 m short of
    them at t = 2.5 s and reverses at up to -2.46 m/s; before the chain bound it hit the stopped
    ego at t = 4.0 s. Under the shield the ego stays clear."""
    from rta import VehicleState, WorldState

    w = WorldState(VehicleState(0.0, 4.0, 0.0, 15.0), (
        VehicleState(30.0, 4.0, 0.0, 15.0),
        *(VehicleState(55.0, y, 0.0, 0.0, crashed=True) for y in (0.0, 4.0, 8.0))))
    infos, others = _shield_episode(w)
    assert min(i["rta_initial"]["initial_state_ok"] for i in infos[:1])
    assert others[0].speed < -1.0 or others[0].position[0] < 49.0  # the leader did back up


def test_leader_crashing_into_a_standing_vehicle_is_avoided() -> None:
    """An IDM leader at 15 m/s that cannot stop before a standing vehicle 15 m ahead of it (it
    needs 18.75 m at 6 m/s²; every lane is blocked): it crashes into it, decelerating at a = -v;
    the ego, starting where it can stop, stays clear. (A scenario test: with the chain bound
    removed the ego still stays clear here, its start leaves room; the chain bound's own tests are
    the queue and rear-end tests above.)"""
    from rta import VehicleState, WorldState

    w = WorldState(VehicleState(-25.0, 4.0, 0.0, 15.0), (
        VehicleState(30.0, 4.0, 0.0, 15.0),
        *(VehicleState(50.0, y, 0.0, 0.0, crashed=True) for y in (0.0, 4.0, 8.0))))
    infos, others = _shield_episode(w)
    assert others[0].crashed  # the leader did crash


def test_a_start_that_violates_the_premises_is_reported() -> None:
    """A world whose vehicle moves backwards, and a crashed vehicle inside another, at the start:
    reported in the first info's ``rta_initial`` (the reversing one 14 m ahead is also inside the
    RSS gap: the start is outside Theorem 1's condition (1)), not crashed on."""
    from rta import OrcaDrive, VehicleState, WorldState
    from rta.highway.scenario import env_from_world
    from rta.highway.shield import SimplexShield

    w = WorldState(VehicleState(0.0, 0.0, 0.0, 10.0), (
        VehicleState(14.0, 0.0, 0.0, -1.0), VehicleState(80.0, 8.0, 0.0, 0.0, crashed=True),
        VehicleState(82.0, 8.0, 0.0, 0.0)))
    env = env_from_world(w)
    sh = SimplexShield(env, baseline=OrcaDrive(), horizon_periods=1)
    info = sh.step([0.0, 0.0])[4]
    premises = {v["premise"] for v in info["rta_initial"]["assumption_violations"]}
    assert premises == {"reversing", "crashed-inside"}
    assert not info["rta_initial"]["initial_state_ok"]
    env.close()
