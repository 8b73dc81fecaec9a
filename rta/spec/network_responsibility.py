"""Who must avoid whom on a network road (:class:`rta.road_network.NetworkRoad`): the
responsibility rules of :class:`rta.spec.network_safety.NetworkSafetySpec`, each read from
highway-env 1.12.2's own code (the lines are cited; docs/roads.md has the measurements).

A rule decides, for one other vehicle and the ego's situation over a flowpipe (its centre's
boxes at every step, the standing tail included), whether *the other vehicle* avoids the ego.
Every vehicle no rule makes responsible is the ego's: it keeps ``clearance_m`` from its
predicted occupancy, and a standing ego from its reach over all later times.

* :func:`follower_rule` (the straight road's R3/R4 on a lane): ``IDMVehicle.act``
  (``vehicle/behavior.py``) brakes for ``road.neighbour_vehicles(self, self.lane_index)``'s front
  vehicle, which (``road/road.py`` ``neighbour_vehicles``) is the nearest vehicle ``v`` with
  ``s <= s_v`` among those for which ``lane.on_lane(v.position, margin=1)`` holds on the follower's
  own closest lane (``Vehicle.on_state_update``: ``get_closest_lane_index``); ``on_lane``
  (``road/lane.py``) is ``|r| <= width / 2 + margin`` and ``-VEHICLE_LENGTH <= s < length +
  VEHICLE_LENGTH``. Without ``neighbour_vehicles_connected_lanes`` (every ``-v0``) the next
  segment is not searched: an ego more than 5 m into the next lane segment is unseen until the
  follower's closest lane switches, at about the joint. So a vehicle is responsible only when the
  ego's centre stays in the window of the follower's lane at every step (its box, every point),
  ahead of the follower, with the RSS gap ``SafetySpec.follower_gap_required_m`` (follower at
  its speed bound, the ego at its lowest speed, braking at most ``ego_brake_mps2``: R4) now.
  Connected lanes only add lanes to the search, so the rule stays sufficient on ``-v1``.
* :func:`entering_rule`: a vehicle on another lane that may enter the ego's (a roundabout entry,
  the merge's ramp, a side lane): ``Road`` (roundabout-v0, merge-v0: ``_make_road``) has no
  priority logic, and ``IDMVehicle.act`` sees the ego only on its closest lane or, during a lane
  change, its ``target_lane_index``; ``follow_road`` switches the target at the lane's end
  without looking at the next lane's traffic. So it does not yield: the ego is responsible.
* :func:`priority_rule`: ``RegulatedRoad.enforce_road_rules`` (``road/regulation.py``, the
  intersection) sets ``target_speed = 0`` on the vehicle ``respect_priorities`` names (lower
  ``lane.priority``, or at equal priority the one behind), but only for a ``ControlledVehicle``
  that is not an ``MDPVehicle`` and only when ``is_conflict_possible`` (constant-speed
  prediction, 3 s) says so; the ego (``Vehicle`` under ``ContinuousAction``) never yields.
  It is not measured yet, so :class:`~rta.spec.network_safety.NetworkSafetySpec` uses it only
  with ``use_priority=True``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from rta.road_network import NetworkLane, NetworkRoad
from rta.spec.network_prediction import NetworkVehicle

__all__ = ["EgoSituation", "LaneWindow", "lane_window", "follower_rule", "entering_rule", "priority_rule",
           "ON_LANE_MARGIN_M", "VEHICLE_LENGTH_M"]

#: ``neighbour_vehicles``'s ``on_lane(..., margin=1)``
ON_LANE_MARGIN_M = 1.0
#: ``AbstractLane.VEHICLE_LENGTH``: ``on_lane``'s window past either end of a lane
VEHICLE_LENGTH_M = 5.0


@dataclass(frozen=True)
class EgoSituation:
    """The ego over a flowpipe: ``lo``, ``hi`` (shape ``(n, 2)``) the boxes of its centre at every
    step (the last one standing when the flowpipe ends stopped), its speed's lower bound at the
    decision, its footprint and, for :func:`priority_rule`, the lane it is on (``None``: unknown)."""

    lo: np.ndarray
    hi: np.ndarray
    speed_lo_mps: float
    length_m: float = 5.0
    width_m: float = 2.0
    lane_priority: int | None = None


@dataclass(frozen=True)
class LaneWindow:
    """The ego's centre boxes read on one lane: ``seen`` iff every point of every box is in the
    lane's ``on_lane`` window (margin 1 m), and the bounds of its lane coordinate ``s``."""

    seen: bool
    s_lo: float
    s_hi: float


def _lipschitz(ln: NetworkLane, r_abs: float) -> tuple[float, float] | None:
    """Bounds on how far ``(s, r)`` of ``local_coordinates`` move per metre of the position, near
    the lane at offsets up to ``r_abs``: a straight lane 1 / 1; an arc of radius ``R`` ``R / (R -
    r)`` in ``s`` (polar angle times ``R``), 1 in ``r``; a sine lane ``1`` in ``s`` (its straight
    base's) and ``1 + |A| w`` in ``r`` (``r`` minus ``A sin(w s + phi)``). ``None``: not bounded."""
    g = ln.geometry
    if ln.kind == "StraightLane":
        return 1.0, 1.0
    if ln.kind == "CircularLane":
        R = float(g.radius)
        return (R / (R - r_abs), 1.0) if r_abs < 0.9 * R else None
    if ln.kind == "SineLane":
        return 1.0, 1.0 + abs(float(g.amplitude)) * float(g.pulsation)
    return None


def lane_window(ln: NetworkLane, lo: np.ndarray, hi: np.ndarray) -> LaneWindow:
    """Whether highway-env's ``neighbour_vehicles`` finds a centre anywhere in the boxes
    ``[lo_k, hi_k]`` on ``ln`` (``on_lane`` with margin 1 m; sound: the box's half diagonal
    times the coordinates' Lipschitz bounds); an arc's angle is read within half a turn of its
    start, as highway-env reads it."""
    s_lo, s_hi, seen = math.inf, -math.inf, True
    w = ln.width_m / 2 + ON_LANE_MARGIN_M
    for a, b in zip(np.asarray(lo, float), np.asarray(hi, float), strict=True):
        c = 0.5 * (a + b)
        rho = 0.5 * float(np.hypot(*(b - a)))
        s, r = ln.local_coordinates(c)
        lip = _lipschitz(ln, abs(r) + rho)
        if lip is None:
            return LaneWindow(False, -math.inf, math.inf)
        ks, kr = lip
        s_lo, s_hi = min(s_lo, s - ks * rho), max(s_hi, s + ks * rho)
        if abs(r) + kr * rho > w or s - ks * rho < -VEHICLE_LENGTH_M or s + ks * rho >= ln.length_m + VEHICLE_LENGTH_M:
            seen = False
        if ln.kind == "CircularLane" and ks * rho > math.pi * float(ln.geometry.radius) / 2:
            return LaneWindow(False, -math.inf, math.inf)
    return LaneWindow(seen, s_lo, s_hi)


def follower_rule(v: NetworkVehicle, ego: EgoSituation, road: NetworkRoad, gap_required, *,
                  position_error_m: float = 0.0, speed_error_mps: float = 0.0) -> bool:
    """True iff ``v`` avoids the ego (see the module docstring): not crashed, on a lane
    (``lane_index``) in whose window the ego's centre is at every step, behind the ego's every
    box on it, with the bumper gap at least ``gap_required(v_f, v_e)`` now (``v_f`` its speed
    bound, ``v_e`` the ego's lowest speed; ``SafetySpec.follower_gap_required_m``)."""
    if v.crashed or v.lane_index is None or tuple(v.lane_index) not in road.lanes:
        return False
    ln = road.lane(tuple(v.lane_index))
    win = lane_window(ln, ego.lo, ego.hi)
    if not win.seen:
        return False
    s_v, _ = ln.local_coordinates(np.array([v.x_m, v.y_m]))
    if s_v + position_error_m >= win.s_lo:  # neighbour_vehicles: the front one has s <= s_v
        return False
    gap = win.s_lo - ego.length_m / 2 - (s_v + position_error_m + v.length_m / 2)
    return gap >= gap_required(max(v.speed_mps, 0.0) + speed_error_mps, max(ego.speed_lo_mps, 0.0))


def entering_rule(v: NetworkVehicle, ego: EgoSituation, road: NetworkRoad) -> bool:
    """A vehicle entering the ego's lane from another (an entry, a ramp, a side lane) does not
    avoid the ego (see the module docstring): always False."""
    return False


def priority_rule(v: NetworkVehicle, ego: EgoSituation, road: NetworkRoad) -> bool:
    """``RegulatedRoad.respect_priorities``: True iff ``v``'s lane has a lower ``priority`` than
    the ego's (then highway-env makes ``v`` yield when it predicts a conflict); unknown lanes or
    priorities: False."""
    if ego.lane_priority is None or v.crashed or v.lane_index is None or tuple(v.lane_index) not in road.lanes:
        return False
    p = getattr(road.lane(tuple(v.lane_index)).geometry, "priority", None)
    return p is not None and int(p) < int(ego.lane_priority)


def ego_situation(lo: Sequence[np.ndarray], hi: Sequence[np.ndarray], speed_lo_mps: float, length_m: float,
                  width_m: float, lane_priority: int | None = None) -> EgoSituation:
    return EgoSituation(np.asarray(lo, float), np.asarray(hi, float), float(speed_lo_mps), float(length_m),
                        float(width_m), lane_priority)
