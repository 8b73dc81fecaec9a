"""The other vehicles predicted on any road network (:class:`rta.road_network.NetworkRoad`): each
vehicle's footprint over time windows ``[t_k, t_{k+1}]`` as sound shapely polygons along its lanes,
their successors and the lanes a lane change may enter (docs/roads.md has the model, each
constant's source and the conformance; :mod:`rta.spec.network_premises` checks it at runtime).

* start lanes: ``lane_index``, every lane near the centre with a close heading, a fan's lanes;
* travel: ``reach``'s 1-D bounds (less reversing once stopped) along the lane graph, on every
  successor (the route is not read);
* laterally (``steering_control``): a band ``[min(r0, -tol), max(r0, tol)]`` around the followed
  lane's centre (:func:`lane_tolerance`), lane changes into ``lane_change_targets`` within
  :func:`lateral_reach` of the centre, successors from the predecessor's band;
* the footprint turned by at most :func:`heading_bound` (per piece, from its largest offset);
* a crashed vehicle slides along its heading by ``|v0| min(t, 1 s)`` plus ``impact_push_max_m``.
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
from rta.spec.network_premises import curvature, footprint_corners, heading_bound, lane_tolerance, lateral_reach

__all__ = ["NetworkVehicle", "NetworkBounds", "predict_on_network", "predict_on_network_detail", "vehicle_pieces",
           "footprint_corners"]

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
    lane_tolerance_m: float = 0.3
    direction_max_rad: float = 1.2
    lateral_speed_scale: float = 1.0
    heading_gain_per_s: float = 5.0
    lateral_gain_per_s: float = 1.0 / 0.6
    heading_ref_max_rad: float = math.pi / 4
    steering_max_rad: float = math.pi / 3
    pursuit_s: float = 0.1
    curve_offset_scale: float = 1.0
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
        def bad(name: str, want: str) -> None:
            raise InvalidInputError(f"NetworkBounds: expected {name} {want}, got {getattr(self, name)!r}")
        for name, v in self.__dict__.items():
            if name != "lane_changes" and (isinstance(v, bool) or not isinstance(v, (int, float))
                                           or not math.isfinite(v)):
                bad(name, "a finite number")
            elif name.startswith("accel_min") and v > 0 or name.startswith("accel_max") and v < 0:
                bad(name, "of the sign that keeps 0 inside [accel_min, accel_max]")
            elif name.endswith("_rad") and name != "heading_step_rad" and not 0.0 <= v <= math.pi:
                bad(name, "in [0, pi]")
            elif not name.startswith(("accel", "lane_changes")) and v < 0:
                bad(name, ">= 0")
        if not 0.0 < self.heading_step_rad <= 0.5:
            bad("heading_step_rad", "in (0, 0.5]")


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


def _h0(v: NetworkVehicle, ln: NetworkLane, s: float) -> float:
    return abs(_wrap(v.heading_rad - ln.heading_at(min(max(s, 0.0), ln.length_m))))


def _start_lanes(v: NetworkVehicle, road: NetworkRoad, b: NetworkBounds,
                 siblings: dict[LaneId, set[LaneId]]) -> list[tuple[LaneId, float, float, float]]:
    """``(lane, s0, r0, h0)`` of every start lane (see the module docstring)."""
    xy = np.array([v.x_m, v.y_m])
    out: dict[LaneId, tuple[LaneId, float, float]] = {}
    for lid, ln in road.lanes.items():
        s, r = ln.local_coordinates(xy)
        m = b.start_margin_m + b.position_error_m
        near = abs(r) <= ln.width_at(min(max(s, 0.0), ln.length_m)) / 2 + m and -m <= s <= ln.length_m + m
        ok = near and abs(_wrap(v.heading_rad - ln.heading_at(s))) <= b.start_heading_max_rad
        if ok or (v.lane_index is not None and tuple(v.lane_index) == lid):
            out[lid] = (lid, s, r, _h0(v, ln, s))
    for lid, s, _, _ in list(out.values()):  # early on a lane of a fan: any lane of the fan
        if s <= b.fan_window_m:
            for m in siblings[lid]:
                if m not in out:
                    sm, rm = road.lane(m).local_coordinates(xy)
                    out[m] = (m, sm, rm, _h0(v, road.lane(m), sm))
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
            r = 1.5 * ln.width_m + b.position_error_m  # a lane-change piece reaches a lane width
            g_hi = max(g_hi, R / max(R - r, 1e-3))
            g_lo = min(g_lo, R / (R + r))
        elif ln.kind == "SineLane":
            g_lo = min(g_lo, math.cos(math.atan(abs(float(ln.geometry.amplitude)) * float(ln.geometry.pulsation))))
    return g_lo * math.cos(min(b.direction_max_rad, math.pi / 2)), g_hi


def _map_s(src: NetworkLane, dst: NetworkLane, s: float) -> float:
    return dst.local_coordinates(src.position(s, 0.0))[0]


def _band_in(src: NetworkLane, dst: NetworkLane, s_pts: Sequence[float], r_lo: float, r_hi: float) -> tuple[float, float]:
    """The offsets in ``dst``'s frame of ``src``'s points ``(s, r_lo)``, ``(s, r_hi)`` over ``s_pts``."""
    rs = [dst.local_coordinates(src.position(s, r))[1] for s in s_pts for r in (r_lo, r_hi)]
    return min(rs), max(rs)


def vehicle_pieces(v: NetworkVehicle, road: NetworkRoad, b: NetworkBounds, t0: float, t1: float,
                   travel: tuple[float, float, float], starts: list[tuple[LaneId, float, float, float]],
                   g: tuple[float, float], v_hi: float = 40.0) -> dict[LaneId, list[float]]:
    """The lane pieces ``lane -> [s_a, s_b, r_lo, r_hi, h0]`` the centre may be in over ``[t0, t1]``
    (``h0``: the heading now against the lane's, carried across switches): ``travel = (P_lo over the
    window, P_hi at t1, lateral reach at t1)``, ``starts``: ``(lane, s0, r0, h0)``."""
    p_lo, p_hi, lat = travel
    g_lo, g_hi = g
    sig_lo = g_lo * p_lo if p_lo >= 0 else g_hi * p_lo
    sig_hi = g_hi * p_hi
    pe, slack = b.position_error_m, b.junction_slack_m
    tols: dict[LaneId, float] = {}

    def tol(lid: LaneId) -> float:
        if lid not in tols:
            tols[lid] = lane_tolerance(road.lane(lid), b, v_hi) + pe
        return tols[lid]

    pieces: dict[LaneId, list[float]] = {}
    used: dict[LaneId, float] = {}
    roads = {lid[:2] for lid, *_ in starts}
    queue: list[tuple[LaneId, float, float, float, float, float, float]] = []
    for lid, s0, r0, h0 in starts:
        lo = max(min(r0 - pe, -tol(lid)), r0 - pe - lat)
        hi = min(max(r0 + pe, tol(lid)), r0 + pe + lat)
        queue.append((lid, s0 + sig_lo - pe, s0 + sig_hi + pe, lo, hi, h0, 0.0))
    while queue:
        lid, a, bb, r_lo, r_hi, h0, lat_used = queue.pop()
        ln = road.lane(lid)
        got = pieces.get(lid)
        tl = 1e-6 + 2 * pe
        if got is not None and got[0] <= a + tl and bb <= got[1] + tl and got[2] <= r_lo + tl \
                and r_hi <= got[3] + tl and h0 <= got[4] + tl and used[lid] <= lat_used + tl:
            continue
        if got is not None:
            a, bb, r_lo, r_hi = min(a, got[0]), max(bb, got[1]), min(r_lo, got[2]), max(r_hi, got[3])
            h0, lat_used = max(h0, got[4]), min(lat_used, used[lid])
        succ = road.successors(lid)
        L = ln.length_m
        top = min(bb, L + slack) if succ else bb
        if a <= top:
            pieces[lid] = [a, top, r_lo, r_hi, h0]
            used[lid] = lat_used
        if succ and bb > L - _SWITCH_M:
            s_pts = sorted({max(L - _SWITCH_M, a), max(min(top, L), a), max(top, a)})
            for nxt in succ:
                dst = road.lane(nxt)
                lo, hi = _band_in(ln, dst, s_pts, r_lo, r_hi)
                jump = abs(_wrap(dst.heading_at(0.0) - ln.heading_at(L)))
                queue.append((nxt, max(a - L, -slack), bb - L, min(lo, -tol(nxt)), max(hi, tol(nxt)), h0 + jump,
                              lat_used))
        if b.lane_changes and a <= top and lat_used < lat:
            lo_s, hi_s = max(a, 0.0), min(max(top, 0.0), L)
            mid = (lo_s + hi_s) / 2
            for j in road.lane_change_targets(lid):
                dst = road.lane(j)
                lo, hi = _band_in(ln, dst, [mid], r_lo, r_hi)
                rem = lat - lat_used
                near = lo if lo > 0 else hi if hi < 0 else 0.0
                jlo, jhi = (max(near - rem, -tol(j)), hi) if near > 0 else (lo, min(near + rem, tol(j)))
                if j[:2] in roads:  # the start road: within the lateral reach of the centre now
                    r0j = dst.local_coordinates((v.x_m, v.y_m))[1]
                    jlo, jhi = max(jlo, r0j - lat - pe), min(jhi, r0j + lat + pe)
                    if jlo > jhi:
                        continue
                ja, jb = sorted((_map_s(ln, dst, a), _map_s(ln, dst, top)))
                turn = abs(_wrap(dst.heading_at(_map_s(ln, dst, mid)) - ln.heading_at(mid)))
                queue.append((j, ja - pe, jb + pe, jlo, jhi, h0 + turn, lat_used + max(0.0, abs(near) - dst.width_m / 2)))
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
                  cap: Polygon, speeds: tuple[float, float]) -> list[Polygon]:
    a, bb, r_lo, r_hi, h0 = piece
    dev = heading_bound(h0, max(abs(r_lo), abs(r_hi)), curvature(ln), b, *speeds)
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
        K = _offset_shape(v, mid, min(dev + turn, math.pi / 2), margin)
        ch = hull.convex_hull  # a segment or a point where the band is one offset wide
        hv = np.asarray(ch.exterior.coords)[:-1] if ch.geom_type == "Polygon" else np.asarray(ch.coords)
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
    return [[w for w, _ in wins] for wins in predict_on_network_detail(vehicles, road, bounds, times)]


def predict_on_network_detail(vehicles: Sequence[NetworkVehicle], road: NetworkRoad, bounds: NetworkBounds,
                              times: Sequence[float]) -> list[list[tuple[Polygon, dict[LaneId, list[float]]]]]:
    """:func:`predict_on_network` with each window's lane pieces (``lane -> [s_a, s_b, r_lo, r_hi,
    h0]``; empty for a crashed vehicle), which the premise check reads to name what was left."""
    t = np.asarray(times, dtype=float).reshape(-1)
    if t.shape[0] < 2 or np.any(t < 0) or np.any(np.diff(t) <= 0):
        raise InvalidInputError(f"predict_on_network: expected >= 2 increasing times >= 0, got {t.tolist()}")
    if not isinstance(road, NetworkRoad) or not isinstance(bounds, NetworkBounds):
        raise InvalidInputError("predict_on_network: expected a NetworkRoad and NetworkBounds, got "
                                f"{type(road).__name__}, {type(bounds).__name__}")
    b = bounds
    g = _geometry_factors(road, b)
    fans = _siblings(road)
    out: list[list[tuple[Polygon, dict[LaneId, list[float]]]]] = []
    for v in vehicles:
        if v.crashed:
            out.append([(w, {}) for w in _crashed_windows(v, b, t)])
            continue
        p_lo, p_hi = _travel(v, b, t)
        starts = _start_lanes(v, road, b, fans)
        v_top = min(v.speed_mps + b.speed_error_mps + b.accel_max_mps2 * float(t[-1]),
                    max(b.speed_max_mps, v.speed_mps + b.speed_error_mps))
        near = {lid for lid, *_ in starts}
        near |= {n for lid in list(near) for n in (*road.successors(lid), *road.lane_change_targets(lid))}
        k_max = max(curvature(road.lane(lid)) for lid in near)
        off = max(road.lane(lid).width_m + lane_tolerance(road.lane(lid), b, v_top) for lid in near) + b.position_error_m
        lat_t = lateral_reach(v, b, t, min(max(h for *_, h in starts), math.pi / 2), k_max, off)
        wins = []
        for k in range(t.shape[0] - 1):
            lo_w = float(min(p_lo[k], p_lo[k + 1]))
            hi_w = float(p_hi[k + 1])
            rad = max(hi_w, b.reverse_speed_max_mps * float(t[k + 1]), 0.0) + b.position_error_m
            ang = np.linspace(0.0, 2 * math.pi, 48, endpoint=False)
            cap = Polygon(np.array([v.x_m, v.y_m]) + (rad + EPS_M) / math.cos(math.pi / 48)
                          * np.column_stack([np.cos(ang), np.sin(ang)]))
            v_hi = min(v.speed_mps + b.speed_error_mps + b.accel_max_mps2 * float(t[k + 1]),
                       max(b.speed_max_mps, v.speed_mps + b.speed_error_mps))
            speeds = (v.speed_mps - b.speed_error_mps + b.accel_min_mps2 * float(t[k + 1]), v_hi)
            lat = min(float(lat_t[k + 1]), max(hi_w, b.reverse_speed_max_mps * float(t[k + 1])))
            pieces = vehicle_pieces(v, road, b, float(t[k]), float(t[k + 1]), (lo_w, hi_w, lat), starts, g, v_hi)
            shapes = [s for lid, pc in pieces.items() for s in _piece_shapes(v, road.lane(lid), pc, b, cap, speeds)]
            # the footprint now, whatever the lanes say (the window's first instant)
            if k == 0:
                shapes.append(MultiPoint(footprint_corners(v.x_m, v.y_m, v.heading_rad, v.length_m + 2 * EPS_M,
                                                           v.width_m + 2 * EPS_M)).convex_hull)
            wins.append((unary_union(shapes), pieces))
        out.append(wins)
    return out
