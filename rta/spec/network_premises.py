"""The runtime premise check of the network prediction (:mod:`rta.spec.network_prediction`): every
other vehicle observed now against the occupancy predicted for it at the previous decision, in
the style of :func:`rta.spec.premises.check` (never silent: a vehicle outside its prediction is
reported, with what it left).

:func:`expect` keeps the prediction made at a decision (polygons and lane pieces per window, the
vehicles' identities, the time); :func:`check` takes the vehicles observed ``elapsed_s`` later
and returns one :class:`NetworkPremiseViolation` per vehicle whose footprint is not covered by
its window's polygon, with the kind:

* ``"crashed"``: the vehicle crashed since (a crash inside a window leaves the model);
* ``"lane"``: its centre is on none of the lanes the prediction carried it along;
* ``"lateral"``: on one of them within the predicted lane-coordinate range, but off the predicted
  offsets (the lane band, a lane change faster than the lateral bound), or its footprint turned
  past the heading bound;
* ``"longitudinal"``: on one of them within the offsets, but outside the lane-coordinate range
  (the travel bounds);

and ``"appeared"`` / ``"vanished"`` for a vehicle not in the prediction / no longer observed,
``"untracked"`` for an observation past the prediction's horizon.

The lateral premises themselves are here too, as the model reads them (highway-env 1.12.2's
``ControlledVehicle.steering_control``, constants in :class:`NetworkBounds`): :func:`lane_tolerance`,
:func:`heading_bound`, :func:`lateral_reach`.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from shapely.geometry import Point, Polygon

from reach.errors import InvalidInputError
from reach.occupancy import _SPEED_GRID, OtherVehicleBounds, motion_direction_max_rad
from rta.road_network import LaneId, NetworkLane, NetworkRoad

# the model's NetworkBounds and NetworkVehicle (rta.spec.network_prediction, which imports this module)
NetworkBounds = Any
NetworkVehicle = Any

__all__ = ["NetworkPremiseViolation", "NetworkExpectation", "expect", "check", "curvature", "lane_tolerance",
           "heading_bound", "lateral_reach", "footprint_corners"]

_TOL = 1e-6


def curvature(ln: NetworkLane) -> float:
    """The lane's largest curvature: ``1/R`` (circular), ``|A| w^2`` (sine), 0 (straight)."""
    if ln.kind == "CircularLane":
        return 1.0 / float(ln.geometry.radius)
    if ln.kind == "SineLane":
        return abs(float(ln.geometry.amplitude)) * float(ln.geometry.pulsation) ** 2
    return 0.0


def lane_tolerance(ln: NetworkLane, b: NetworkBounds, v_hi: float) -> float:
    """The half-width of the band around the centre of a lane a vehicle follows: ``lane_tolerance_m``
    plus, on a curve, ``steering_control``'s steady offset ``|r| = v/k_lat |sin(k (tau_p v - L/2))|``
    (heading rate ``v k`` needs ``k_h e = v k``, the slip ``L k / 2``) bounded by its argument, over
    ``[0, v_hi]``, times ``curve_offset_scale``."""
    k = curvature(ln)
    if k == 0.0:
        return b.lane_tolerance_m
    v = np.linspace(0.0, max(v_hi, 0.0), 41)
    off = v / b.lateral_gain_per_s * k * np.abs(b.pursuit_s * v - 2.5)
    return b.lane_tolerance_m + b.curve_offset_scale * float(off.max())


def _curve_heading(k: float, b: NetworkBounds, v_hi: float) -> float:
    """On a lane of curvature ``k``: the look-ahead ``k v tau_p`` of the heading reference plus the
    lag ``k v / k_h`` of the heading behind it (the heading rate ``v k`` the lane turns at)."""
    return k * max(v_hi, 0.0) * (b.pursuit_s + 1.0 / b.heading_gain_per_s)


def _reference(offset: float, v_lo: float, b: NetworkBounds) -> float:
    """``steering_control``'s heading reference off the lane: ``arcsin(k_lat |r| / v)`` clipped to
    ``heading_ref_max_rad`` (the largest at the lowest speed ``v_lo``)."""
    if v_lo <= 1e-9:
        return b.heading_ref_max_rad
    return min(b.heading_ref_max_rad, math.asin(min(1.0, b.lateral_gain_per_s * offset / v_lo)))


def heading_bound(h0: float, offset: float, k: float, b: NetworkBounds, v_lo: float, v_hi: float) -> float:
    """``|heading - lane heading|`` while following a lane with ``|r| <= offset``: ``steering_control``
    moves the heading toward its reference without overshoot (a first-order law, slower when the
    steering clips), so it stays within ``max(heading now, reference)``, plus the curve's terms."""
    return min(math.pi / 2, max(h0, _reference(offset, v_lo, b)) + _curve_heading(k, b, v_hi))


def lateral_reach(v: NetworkVehicle, b: NetworkBounds, t: np.ndarray, h0: float, k: float,
                  offset_max: float) -> np.ndarray:
    """How far the centre may move across the lanes over ``[0, t]``: ``int |dr/dt|``, ``|dr/dt| <=
    u sin(theta)`` at speed ``u``; ``theta <= max(H, theta_0(u))`` plus the curve's terms, with
    ``theta_0`` ``reach.motion_direction_max_rad``'s direction bound from a heading of 0 (slip
    ``arctan(tan(steering_max) / 2)``, ``|r| <= offset_max``) and ``H`` the heading bound: the
    heading now ``h0`` or the reference at the lowest speed since now, ``>= (v0 + u - 6 tau) / 2``
    for a speed ``u`` at ``tau`` (a vehicle slows and speeds up at most ``|a|``); the sup over
    ``u`` in ``[v_lo(tau), v_hi(tau)]``, an upper Riemann sum on 0.05 s; ``reverse_speed_max_mps``
    once it may reverse. Times ``lateral_speed_scale``."""
    t_end = float(np.max(t))
    n = max(1, int(math.ceil(t_end / 0.05 - 1e-9)))
    tau = np.linspace(0.0, n * 0.05, n + 1)[1:]
    v0, e = v.speed_mps, b.speed_error_mps
    ob = OtherVehicleBounds(heading_max_rad=0.0, slip_max_rad=math.atan(math.tan(b.steering_max_rad) / 2),
                            heading_gain_per_s=b.heading_gain_per_s, lateral_gain_per_s=b.lateral_gain_per_s,
                            heading_ref_max_rad=b.heading_ref_max_rad, lateral_offset_max_m=offset_max,
                            length_m=v.length_m, heading_from_steering=True)
    u = _SPEED_GRID[_SPEED_GRID <= max(b.speed_max_mps, v0 + e) + 0.05]
    th0 = motion_direction_max_rad(u, ob, heading_now_rad=0.0)
    top = u + 0.05
    rate = np.empty_like(tau)
    a_span = max(b.accel_max_mps2, -b.accel_min_mps2)
    for i, ti in enumerate(tau):
        lo, hi = v0 - e + b.accel_min_mps2 * ti, v0 + e + b.accel_max_mps2 * ti
        sel = (top >= lo) & (u <= hi)
        m = np.maximum((v0 - e + u[sel] - a_span * ti) / 2, lo)  # the lowest speed since now
        ref = np.array([_reference(offset_max, float(x), b) for x in m]) if m.size else m
        th = np.maximum(np.maximum(h0, ref), th0[sel]) + _curve_heading(k, b, float(hi))
        rate[i] = float(np.max(np.minimum(top[sel], max(hi, 0.0) + 0.05) * np.sin(np.minimum(th, math.pi / 2)))) \
            if m.size else 0.0
        if lo < 0.0 or v0 < 0.0:
            rate[i] = max(rate[i], b.reverse_speed_max_mps)
    D = np.concatenate([[0.0], np.cumsum(rate * 0.05)])
    idx = np.clip(np.ceil(np.asarray(t, float) / 0.05 - 1e-9).astype(int), 0, n)
    return b.lateral_speed_scale * D[idx]


@dataclass(frozen=True)
class NetworkPremiseViolation:
    """One vehicle outside its predicted occupancy: ``vehicle`` (its identity), ``premise`` (see
    the module docstring), ``amount`` (m: how far the farthest corner lies outside, 0 for events)
    and ``detail``."""

    vehicle: int
    premise: str
    amount: float
    detail: str

    def to_dict(self) -> dict[str, Any]:
        return {"vehicle": self.vehicle, "premise": self.premise, "amount": round(float(self.amount), 4),
                "detail": self.detail}


@dataclass(frozen=True)
class NetworkExpectation:
    """The prediction made at world time ``time_s`` for the vehicles ``ids``, at ``times``:
    ``windows[i][k] = (polygon, pieces)`` of vehicle ``ids[i]`` over ``[times[k], times[k+1]]``."""

    ids: tuple[int, ...]
    crashed: tuple[bool, ...]
    times: tuple[float, ...]
    windows: tuple[tuple[tuple[Polygon, dict[LaneId, list[float]]], ...], ...]
    road: NetworkRoad
    time_s: float = 0.0


def expect(vehicles: Sequence[NetworkVehicle], road: NetworkRoad, times: Sequence[float], windows: Sequence[Any],
           time_s: float = 0.0) -> NetworkExpectation:
    """The prediction at a decision made at world time ``time_s``: ``windows`` is
    ``predict_on_network_detail(vehicles, road, bounds, times)`` (identities must be unique)."""
    ids = tuple(v.vehicle_id for v in vehicles)
    if len(set(ids)) != len(ids) or any(i < 0 for i in ids):
        raise InvalidInputError(f"network_premises.expect: expected unique vehicle ids >= 0, got {ids}")
    det = list(windows)
    if len(det) != len(ids):
        raise InvalidInputError(f"network_premises.expect: expected one prediction per vehicle, got {len(det)} "
                                f"for {len(ids)}")
    return NetworkExpectation(ids, tuple(v.crashed for v in vehicles), tuple(float(t) for t in times),
                              tuple(tuple(w) for w in det), road, float(time_s))


def footprint_corners(x: float, y: float, heading: float, length: float, width: float) -> np.ndarray:
    """The 4 corners of a vehicle's footprint (highway-env's ``polygon``: the rectangle)."""
    c, s = math.cos(heading), math.sin(heading)
    q = np.array([[-1, -1], [1, -1], [1, 1], [-1, 1]], float) * [length / 2, width / 2]
    return np.array([x, y]) + q @ np.array([[c, s], [-s, c]])


def _window(times: tuple[float, ...], e: float) -> int | None:
    if e < times[0] - _TOL or e > times[-1] + _TOL:
        return None
    k = int(np.searchsorted(np.asarray(times), e - 1e-9)) - 1
    return min(max(k, 0), len(times) - 2)


def _kind(road: NetworkRoad, pieces: dict[LaneId, list[float]], w: NetworkVehicle) -> str:
    """What the centre left: ``"lateral"`` beside a piece (within its lane-coordinate range and
    two lane widths of it) or inside one (the footprint turned past the heading bound),
    ``"longitudinal"`` within a piece's offsets but ahead of or behind it, else ``"lane"``."""
    xy = np.array([w.x_m, w.y_m])
    kind = "lane"
    for lid, (a, bb, r_lo, r_hi, _h0) in pieces.items():
        ln = road.lane(lid)
        s, r = ln.local_coordinates(xy)
        if a - _TOL <= s <= bb + _TOL and r_lo - 2 * ln.width_m <= r <= r_hi + 2 * ln.width_m:
            return "lateral"
        if r_lo - _TOL <= r <= r_hi + _TOL:
            kind = "longitudinal"
    return kind


def check(expected: NetworkExpectation | None, vehicles: Sequence[NetworkVehicle], *,
          elapsed_s: float | None = None, time_s: float | None = None) -> tuple[NetworkPremiseViolation, ...]:
    """Every vehicle of ``vehicles`` (observed ``elapsed_s`` after the expectation, or at world
    time ``time_s``) whose footprint is outside the window of its prediction holding that time,
    and every vehicle that appeared or vanished. ``None``: nothing to compare."""
    if expected is None:
        return ()
    if elapsed_s is None:
        if time_s is None:
            raise InvalidInputError("network_premises.check: expected elapsed_s or time_s")
        elapsed_s = time_s - expected.time_s
    e = float(elapsed_s)
    where = {v: i for i, v in enumerate(expected.ids)}
    now = {v.vehicle_id for v in vehicles}
    out = [NetworkPremiseViolation(v, "vanished", 0.0, f"vehicle {v} left the road since the prediction")
           for v in expected.ids if v not in now]
    k = _window(expected.times, e)
    if k is None:
        return (*out, NetworkPremiseViolation(-1, "untracked", e, f"observed {e:.2f} s after the prediction, which "
                                              f"covers {expected.times[0]:.2f}-{expected.times[-1]:.2f} s"))
    for w in vehicles:
        i = where.get(w.vehicle_id)
        if i is None:
            out.append(NetworkPremiseViolation(w.vehicle_id, "appeared", 0.0,
                                               f"vehicle {w.vehicle_id} was not predicted: no occupancy covers it"))
            continue
        poly, pieces = expected.windows[i][k]
        fp = Polygon(footprint_corners(w.x_m, w.y_m, w.heading_rad, w.length_m, w.width_m))
        if poly.covers(fp):
            continue
        far = max(poly.distance(Point(c)) for c in np.asarray(fp.exterior.coords)[:-1])
        if w.crashed and not expected.crashed[i]:
            kind = "crashed"
        else:
            kind = "lateral" if not pieces else _kind(expected.road, pieces, w)
        out.append(NetworkPremiseViolation(
            w.vehicle_id, kind, float(far),
            f"vehicle {w.vehicle_id} at ({w.x_m:.2f}, {w.y_m:.2f}) heading {w.heading_rad:.3f} on {w.lane_index}, "
            f"{e:.2f} s after the prediction: footprint {far:.3f} m outside window "
            f"[{expected.times[k]:.2f}, {expected.times[k + 1]:.2f}] s ({kind})"))
    return tuple(out)
