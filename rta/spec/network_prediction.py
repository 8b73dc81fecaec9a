"""The other vehicles predicted on any road network (:class:`rta.road_network.NetworkRoad`): each
vehicle's footprint over time windows ``[t_k, t_{k+1}]`` as sound shapely polygons, carried
along its lanes, their successors and the lanes a lane change may enter.

Per vehicle (a :class:`NetworkVehicle`: centre, heading, speed, footprint, highway-env's
``lane_index``, crashed) and window:

* **start lanes**: highway-env's ``lane_index`` (the closest lane, weighted with the heading) and
  every lane whose region, widened by ``start_margin_m``, holds the centre with a heading within
  ``start_heading_max_rad`` of the lane's: highway-env recomputes ``lane_index`` as the closest
  lane at every step, so where lanes overlap (a junction's fan of lanes, a roundabout entry) the
  vehicle may follow a lane that is not the one reported, or jump between them without a graph
  transition; every such lane starts a branch;
* **travel**: the path length over ``[0, t]`` lies in ``[P_lo(t), P_hi(t)]``
  (``reach.other_vehicle_reach_bounds`` with its speed and acceleration bounds, along a heading
  of 0: the 1-D travel bounds), less ``reverse_speed_max_mps`` per second once the vehicle may
  have stopped (IDM reverses within its jam distance);
* **progress along the lane graph**: the lane coordinate grows by at most ``g_hi P_hi`` and at
  least ``g_lo P_lo`` (``g_hi = max R / (R - r_in)`` over the circular lanes reached, the centre
  at most ``r_in`` inside the centre line; ``g_lo`` the cosine of ``direction_max_rad`` times the
  least ``R / (R + r_out)``), from ``s0`` on each start lane; past a lane's end (highway-env's
  ``follow_road`` switches from ``length - 2.5 m``) on **every** successor (the route is not read:
  ``RoadNetwork.next_lane`` with any route picks one of ``NetworkRoad.successors``), each lane
  kept ``junction_slack_m`` past its end and each successor from ``-junction_slack_m``;
* **laterally**: each lane covered across its whole region widened by ``lane_margin_m`` (lane
  keeping, a lane change's overshoot, the offsets at lane switches); with ``lane_changes`` a lane
  change into ``NetworkRoad.lane_change_targets`` at any time (MOBIL decides every
  ``LANE_CHANGE_DELAY`` on a timer the observer does not see), the ``k``-th one once the centre
  can have moved the lateral distance to that lane at ``lateral_speed_max_mps``;
* **the centre's disc**: the centre stays within ``max(P_hi, reverse t)`` of where it was;
* **the footprint**: each piece (a lane's ``[s_a, s_b] x [r_lo, r_hi]``, cut where the lane
  heading turns by ``2 heading_step_rad``) as the convex hull of its sampled edges (the chord
  error added: 0 on a straight lane, the sagitta on a circular one, ``h^2 |A| w^2 / 8`` on a sine
  lane), Minkowski-summed with the footprint rotated by at most ``heading_deviation_max_rad``
  from the lane heading (the box of ``reach.occupancy``'s half extents, cut by the footprint's
  circumscribed disc);
* a **crashed** vehicle (``a = -v``, steering 0) slides along its heading by at most
  ``|v0| min(t, 1 s)`` (``reach.other_vehicle_reach_bounds``' crashed model), plus
  ``impact_push_max_m`` (another vehicle may still hit it).

A vehicle that crashes inside a window leaves the model from then on (it slides straight off a
curved lane): the premise is that no other vehicle crashes within the window, reported by the
conformance test. Straight, circular and sine lanes are read (the lanes of every highway-env
environment but the poly-lane ones); a window reaching a poly lane is refused.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from shapely.geometry import MultiPoint, Polygon
from shapely.ops import unary_union

from reach.errors import InvalidInputError
from reach.occupancy import OtherVehicleBounds, other_vehicle_reach_bounds
from rta.lane_polygons import EPS_M, sine_margin
from rta.road_network import LaneId, NetworkLane, NetworkRoad

__all__ = ["NetworkVehicle", "NetworkBounds", "predict_on_network", "vehicle_pieces", "footprint_corners"]

#: highway-env's ``follow_road`` switches once past ``length - VEHICLE_LENGTH / 2``
_SWITCH_M = 2.5
_KINDS = ("StraightLane", "CircularLane", "SineLane")
_DISC_SIDES = 24


@dataclass(frozen=True)
class NetworkVehicle:
    """One other vehicle as observed: centre ``(x, y)``, heading, speed, footprint, highway-env's
    ``lane_index`` (``None``: every lane near it is a start lane) and whether it is crashed."""

    x_m: float
    y_m: float
    heading_rad: float
    speed_mps: float
    length_m: float = 5.0
    width_m: float = 2.0
    lane_index: LaneId | None = None
    crashed: bool = False
    vehicle_id: int = -1


@dataclass(frozen=True)
class NetworkBounds:
    """The declared model of the other vehicles on a network road (defaults: highway-env's
    IDM/MOBIL vehicles, measured in ``tests/rta/test_network_prediction.py``)."""

    accel_min_mps2: float = -6.0
    accel_max_mps2: float = 6.0
    speed_max_mps: float = 40.0 + 6.0 * 0.1
    reverse_speed_max_mps: float = 3.6
    lane_margin_m: float = 0.5
    heading_deviation_max_rad: float = 0.9
    direction_max_rad: float = 1.2
    lateral_speed_max_mps: float = 12.0
    lane_changes: bool = True
    start_margin_m: float = 0.5
    start_heading_max_rad: float = math.pi / 2
    junction_slack_m: float = 3.0
    fan_window_m: float = 10.0
    heading_step_rad: float = 0.1
    impact_push_max_m: float = 0.5
    position_error_m: float = 0.0
    speed_error_mps: float = 0.0

    def __post_init__(self) -> None:
        for name, v in self.__dict__.items():
            if name == "lane_changes":
                continue
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
                raise InvalidInputError(f"NetworkBounds: expected {name} a finite number, got {v!r}")
        if not self.accel_min_mps2 <= 0.0 <= self.accel_max_mps2:
            raise InvalidInputError(f"NetworkBounds: expected accel_min <= 0 <= accel_max, got "
                                    f"{self.accel_min_mps2}, {self.accel_max_mps2}")
        for name in ("speed_max_mps", "reverse_speed_max_mps", "lane_margin_m", "lateral_speed_max_mps",
                     "start_margin_m", "junction_slack_m", "fan_window_m", "impact_push_max_m", "position_error_m",
                     "speed_error_mps"):
            if getattr(self, name) < 0:
                raise InvalidInputError(f"NetworkBounds: expected {name} >= 0, got {getattr(self, name)}")
        for name in ("heading_deviation_max_rad", "direction_max_rad", "start_heading_max_rad"):
            if not 0.0 <= getattr(self, name) <= math.pi:
                raise InvalidInputError(f"NetworkBounds: expected 0 <= {name} <= pi, got {getattr(self, name)}")
        if not 0.0 < self.heading_step_rad <= 0.5:
            raise InvalidInputError(f"NetworkBounds: expected 0 < heading_step_rad <= 0.5, got "
                                    f"{self.heading_step_rad}")


def footprint_corners(x: float, y: float, heading: float, length: float, width: float) -> np.ndarray:
    """The 4 corners of a vehicle's footprint (highway-env's ``polygon``: the rectangle)."""
    c, s = math.cos(heading), math.sin(heading)
    q = np.array([[-1, -1], [1, -1], [1, 1], [-1, 1]], float) * [length / 2, width / 2]
    return np.array([x, y]) + q @ np.array([[c, s], [-s, c]])


def _wrap(a: float) -> float:
    return (a + math.pi) % (2 * math.pi) - math.pi


def _travel(v: NetworkVehicle, b: NetworkBounds, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(P_lo, P_hi)`` at ``t``: the path length's bounds from ``reach``'s 1-D travel bounds (a
    heading of 0, no slip), the reversing allowance after the earliest stop subtracted."""
    ob = OtherVehicleBounds(accel_min_mps2=b.accel_min_mps2, accel_max_mps2=b.accel_max_mps2,
                            speed_max_mps=max(b.speed_max_mps, 0.0), heading_max_rad=0.0,
                            length_m=v.length_m, width_m=v.width_m)
    lo, hi = other_vehicle_reach_bounds((0.0, 0.0, 0.0, max(v.speed_mps, 0.0)), ob, t,
                                        speed_error_mps=b.speed_error_mps)
    p_lo, p_hi = lo[:, 0].copy(), hi[:, 0].copy()
    v_lo = max(v.speed_mps - b.speed_error_mps, 0.0)
    t_stop = v_lo / -b.accel_min_mps2 if b.accel_min_mps2 < 0 else math.inf
    if v.speed_mps < 0.0:  # reversing now: backward at most at the reversing bound
        t_stop = 0.0
    p_lo -= b.reverse_speed_max_mps * np.maximum(t - t_stop, 0.0)
    return p_lo, p_hi


def _check_kind(lane: NetworkLane) -> None:
    if lane.kind not in _KINDS:
        raise InvalidInputError(f"predict_on_network: expected lanes of kinds {', '.join(_KINDS)}, got lane "
                                f"{lane.lane_id!r}: {lane.kind}")


def _siblings(road: NetworkRoad) -> dict[LaneId, set[LaneId]]:
    """Per lane, the other successors of its predecessors (the lanes of the same fan)."""
    out: dict[LaneId, set[LaneId]] = {lid: set() for lid in road.lanes}
    for lid in road.lanes:
        fan = road.successors(lid)
        for m in fan:
            out[m].update(x for x in fan if x != m)
    return out


def _start_lanes(v: NetworkVehicle, road: NetworkRoad, b: NetworkBounds,
                 siblings: dict[LaneId, set[LaneId]]) -> list[tuple[LaneId, float, float]]:
    """``(lane, s0, r0)`` of every start lane (see the module docstring)."""
    xy = np.array([v.x_m, v.y_m])
    out: dict[LaneId, tuple[LaneId, float, float]] = {}
    for lid, ln in road.lanes.items():
        s, r = ln.local_coordinates(xy)
        m = b.start_margin_m + b.position_error_m
        near = abs(r) <= ln.width_at(min(max(s, 0.0), ln.length_m)) / 2 + m and -m <= s <= ln.length_m + m
        ok = near and abs(_wrap(v.heading_rad - ln.heading_at(s))) <= b.start_heading_max_rad
        if ok or (v.lane_index is not None and tuple(v.lane_index) == lid):
            out[lid] = (lid, s, r)
    for lid, s, _ in list(out.values()):  # early on a lane of a fan: any lane of the fan
        if s <= b.fan_window_m:
            for m in siblings[lid]:
                if m not in out:
                    sm, rm = road.lane(m).local_coordinates(xy)
                    out[m] = (m, sm, rm)
    if not out:
        raise InvalidInputError(f"predict_on_network: expected vehicle {v.vehicle_id} near a lane of the road, "
                                f"got centre ({v.x_m:.2f}, {v.y_m:.2f}) off every lane")
    return list(out.values())


def _geometry_factors(road: NetworkRoad, b: NetworkBounds) -> tuple[float, float]:
    """``(g_lo, g_hi)``: how the lane coordinate's rate relates to the speed on the road's lanes."""
    g_lo, g_hi = 1.0, 1.0
    for ln in road.lanes.values():
        if ln.kind == "CircularLane":
            R = float(ln.geometry.radius)
            r = ln.width_m / 2 + b.lane_margin_m + b.position_error_m
            g_hi = max(g_hi, R / max(R - r, 1e-3))
            g_lo = min(g_lo, R / (R + r))
        elif ln.kind == "SineLane":
            g_lo = min(g_lo, math.cos(math.atan(abs(float(ln.geometry.amplitude)) * float(ln.geometry.pulsation))))
    return g_lo * math.cos(min(b.direction_max_rad, math.pi / 2)), g_hi


def _map_s(src: NetworkLane, dst: NetworkLane, s: float) -> float:
    return dst.local_coordinates(src.position(s, 0.0))[0]


def _lateral_gap(src: NetworkLane, dst: NetworkLane, s: float, r_side: float) -> float:
    """The lateral distance from ``r_side`` (toward ``dst``) on ``src`` to ``dst``'s widened region."""
    _, off = src.local_coordinates(dst.position(_map_s(src, dst, s), 0.0))
    return max(0.0, abs(off) - dst.width_m / 2 - r_side)


def vehicle_pieces(v: NetworkVehicle, road: NetworkRoad, b: NetworkBounds, t0: float, t1: float,
                   travel: tuple[float, float, float], starts: list[tuple[LaneId, float, float]],
                   g: tuple[float, float]) -> dict[LaneId, list[float]]:
    """The lane pieces ``lane -> [s_a, s_b, r_lo, r_hi]`` the centre may be in over ``[t0, t1]``:
    ``travel = (P_lo over the window, P_hi at t1, lateral reach at t1)``."""
    p_lo, p_hi, lat = travel
    g_lo, g_hi = g
    sig_lo = g_lo * p_lo if p_lo >= 0 else g_hi * p_lo
    sig_hi = g_hi * p_hi
    pe, m, slack = b.position_error_m, b.lane_margin_m, b.junction_slack_m
    pieces: dict[LaneId, list[float]] = {}
    queue: list[tuple[LaneId, float, float, float, float, float]] = []
    for lid, s0, r0 in starts:
        hw = road.lane(lid).width_m / 2 + m
        queue.append((lid, s0 + sig_lo - pe, s0 + sig_hi + pe, min(r0 - pe, -hw), max(r0 + pe, hw), 0.0))
    used: dict[LaneId, float] = {}
    while queue:
        lid, a, bb, r_lo, r_hi, lat_used = queue.pop()
        ln = road.lane(lid)
        got = pieces.get(lid)
        tol = 1e-6 + 2 * pe
        if got is not None and got[0] <= a + tol and bb <= got[1] + tol and got[2] <= r_lo + tol \
                and r_hi <= got[3] + tol and used[lid] <= lat_used + tol:
            continue
        if got is not None:
            a, bb, r_lo, r_hi = min(a, got[0]), max(bb, got[1]), min(r_lo, got[2]), max(r_hi, got[3])
            lat_used = min(lat_used, used[lid])
        succ = road.successors(lid)
        L = ln.length_m
        top = min(bb, L + slack) if succ else bb
        if a <= top:
            pieces[lid] = [a, top, r_lo, r_hi]
            used[lid] = lat_used
        if succ and bb > L - _SWITCH_M:
            for nxt in succ:
                hw = road.lane(nxt).width_m / 2 + m
                queue.append((nxt, max(a - L, -slack), bb - L, min(r_lo, -hw), max(r_hi, hw), lat_used))
        if b.lane_changes and a <= top:
            lo_s, hi_s = max(a, 0.0), min(max(top, 0.0), L)
            for j in road.lane_change_targets(lid):
                dst = road.lane(j)
                need = lat_used + _lateral_gap(ln, dst, (lo_s + hi_s) / 2, 0.0)
                if need > lat:
                    continue
                ja, jb = sorted((_map_s(ln, dst, a), _map_s(ln, dst, top)))
                hw = dst.width_m / 2 + m
                queue.append((j, ja - pe, jb + pe, -hw, hw, need))
    return {k: p for k, p in pieces.items() if p[0] <= p[1]}


def _chunk_margin(ln: NetworkLane, h: float, r_abs: float) -> float:
    """The chord error of a piece's edges sampled every ``h`` (lane coordinate) apart."""
    if ln.kind == "CircularLane":
        R = float(ln.geometry.radius)
        d = h / R
        return (R + r_abs) * (1 - math.cos(d / 2))
    if ln.kind == "SineLane":
        return sine_margin(ln.geometry, h)
    return 0.0


def _offset_shape(v: NetworkVehicle, heading: float, dev: float, margin: float) -> np.ndarray:
    """Vertices of a convex polygon holding the footprint turned by at most ``dev`` from
    ``heading`` (centred at 0), widened by ``margin``: the box of half extents
    ``L/2 + W/2 sin d, L/2 sin d + W/2`` (``reach.occupancy``'s), cut by the circumscribed disc."""
    L, W = v.length_m, v.width_m
    rad = 0.5 * math.hypot(L, W) + margin
    if dev < math.pi / 2:
        sd = math.sin(dev)
        hx, hy = L / 2 + W / 2 * sd + margin, L / 2 * sd + W / 2 + margin
        c, s = math.cos(heading), math.sin(heading)
        box = Polygon(np.array([[-hx, -hy], [hx, -hy], [hx, hy], [-hx, hy]]) @ np.array([[c, s], [-s, c]]))
    else:
        box = None
    ang = np.linspace(0.0, 2 * math.pi, _DISC_SIDES, endpoint=False)
    disc = Polygon(rad / math.cos(math.pi / _DISC_SIDES) * np.column_stack([np.cos(ang), np.sin(ang)]))
    shape = disc if box is None else box.intersection(disc)
    return np.asarray(shape.exterior.coords)[:-1]


def _piece_shapes(v: NetworkVehicle, ln: NetworkLane, piece: list[float], b: NetworkBounds,
                  cap: Polygon) -> list[Polygon]:
    a, bb, r_lo, r_hi = piece
    _check_kind(ln)
    if ln.kind == "CircularLane":
        step = 2 * b.heading_step_rad * float(ln.geometry.radius)
    elif ln.kind == "SineLane":
        curv = abs(float(ln.geometry.amplitude)) * float(ln.geometry.pulsation) ** 2
        step = 2 * b.heading_step_rad / max(curv, 1e-9)
    else:
        step = math.inf
    n = max(1, math.ceil((bb - a) / step)) if math.isfinite(step) else 1
    edges = np.linspace(a, bb, n + 1)
    out = []
    for k in range(n):
        sa, sb = float(edges[k]), float(edges[k + 1])
        sub = 1 if ln.kind == "StraightLane" else 4
        ss = np.linspace(sa, sb, sub + 1)
        pts = [ln.position(s, r) for s in ss for r in (r_lo, r_hi)]
        hull = MultiPoint(pts).convex_hull.intersection(cap)
        if hull.is_empty:
            continue
        hs = [ln.heading_at(s) for s in ss]
        mid = ln.heading_at((sa + sb) / 2)
        turn = max(abs(_wrap(h - mid)) for h in hs)
        if ln.kind == "SineLane":  # heading between samples: |A| w^2 per metre
            curv = abs(float(ln.geometry.amplitude)) * float(ln.geometry.pulsation) ** 2
            turn += curv * (sb - sa) / sub / 2
        margin = _chunk_margin(ln, (sb - sa) / sub, max(abs(r_lo), abs(r_hi))) + b.position_error_m + EPS_M
        K = _offset_shape(v, mid, min(b.heading_deviation_max_rad + turn, math.pi / 2), margin)
        hv = np.asarray(hull.exterior.coords)[:-1] if hull.geom_type == "Polygon" else \
            np.asarray(hull.convex_hull.exterior.coords)[:-1]
        out.append(MultiPoint((hv[:, None, :] + K[None, :, :]).reshape(-1, 2)).convex_hull)
    return out


def _crashed_windows(v: NetworkVehicle, b: NetworkBounds, t: np.ndarray) -> list[Polygon]:
    """A crashed vehicle slides along its heading by ``[0, v0 min(t, 1 s)]`` (backward for a
    negative speed), plus the push margin."""
    m = b.impact_push_max_m + b.position_error_m + EPS_M
    corners = footprint_corners(0.0, 0.0, v.heading_rad, v.length_m + 2 * m, v.width_m + 2 * m)
    d = np.array([math.cos(v.heading_rad), math.sin(v.heading_rad)])
    v_hi, v_lo = v.speed_mps + b.speed_error_mps, v.speed_mps - b.speed_error_mps
    out = []
    for k in range(len(t) - 1):
        far = min(float(t[k + 1]), 1.0)
        ends = [0.0, max(v_hi, 0.0) * far, min(v_lo, 0.0) * far]
        pts = np.vstack([np.array([v.x_m, v.y_m]) + e * d + corners for e in ends])
        out.append(MultiPoint(pts).convex_hull)
    return out


def predict_on_network(vehicles: Sequence[NetworkVehicle], road: NetworkRoad, bounds: NetworkBounds,
                       times: Sequence[float]) -> list[list[Polygon]]:
    """Per vehicle, per window ``[times[k], times[k+1]]`` (times from the observation, increasing,
    ``times[0] >= 0``): a polygon holding its footprint at every time of the window (see the
    module docstring for the model and its premises)."""
    t = np.asarray(times, dtype=float).reshape(-1)
    if t.shape[0] < 2 or np.any(t < 0) or np.any(np.diff(t) <= 0):
        raise InvalidInputError(f"predict_on_network: expected >= 2 increasing times >= 0, got {t.tolist()}")
    if not isinstance(road, NetworkRoad) or not isinstance(bounds, NetworkBounds):
        raise InvalidInputError("predict_on_network: expected a NetworkRoad and NetworkBounds, got "
                                f"{type(road).__name__}, {type(bounds).__name__}")
    g = _geometry_factors(road, bounds)
    fans = _siblings(road)
    out: list[list[Polygon]] = []
    for v in vehicles:
        if v.crashed:
            out.append(_crashed_windows(v, bounds, t))
            continue
        p_lo, p_hi = _travel(v, bounds, t)
        starts = _start_lanes(v, road, bounds, fans)
        wins = []
        for k in range(t.shape[0] - 1):
            lo_w = float(min(p_lo[k], p_lo[k + 1]))
            hi_w = float(p_hi[k + 1])
            rad = max(hi_w, bounds.reverse_speed_max_mps * float(t[k + 1]), 0.0) + bounds.position_error_m
            ang = np.linspace(0.0, 2 * math.pi, 48, endpoint=False)
            cap = Polygon(np.array([v.x_m, v.y_m]) + (rad + EPS_M) / math.cos(math.pi / 48)
                          * np.column_stack([np.cos(ang), np.sin(ang)]))
            lat = min(bounds.lateral_speed_max_mps * float(t[k + 1]), hi_w)
            pieces = vehicle_pieces(v, road, bounds, float(t[k]), float(t[k + 1]), (lo_w, hi_w, lat), starts, g)
            shapes = [s for lid, pc in pieces.items() for s in _piece_shapes(v, road.lane(lid), pc, bounds, cap)]
            # the footprint now, whatever the lanes say (the window's first instant)
            if k == 0:
                shapes.append(MultiPoint(footprint_corners(v.x_m, v.y_m, v.heading_rad, v.length_m + 2 * EPS_M,
                                                           v.width_m + 2 * EPS_M)).convex_hull)
            wins.append(unary_union(shapes))
        out.append(wins)
    return out
