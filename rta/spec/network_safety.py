"""phi_safe on any road network (:class:`rta.road_network.NetworkRoad`): the check of an ego
flowpipe against the road and the other vehicles' predicted occupancies
(:func:`rta.spec.network_prediction.predict_on_network`), with the responsibility rules of
:mod:`rta.spec.network_responsibility` (docs/roads.md, "phi_safe on any road").

* **R1 road**: every step set's footprint (``reach.ego_occupancy``'s zonotope, its polygon) in
  ``road.drivable_inner`` (inside the true lanes; the union closed by 1e-5 m, which fills the
  slivers that the lanes' own 1e-6 m guards leave at their joints);
* **R2 clearance**: ``clearance_m`` between the footprint at each step time and the occupancy
  polygon of the window holding that time, for every vehicle no rule makes responsible, and
  for every static obstacle (highway-env's ``road.objects``: the merge's end of ramp);
* **R3/R4** through :func:`~rta.spec.network_responsibility.follower_rule`: a follower that
  sees the ego on its lane at every step, at the RSS gap now, avoids it (the ego brakes at most
  ``ego_brake_mps2``; the backup's brake is that bound); a vehicle behind on the ego's lane
  window without the gap is the ego's, and a failed clearance there is reported ``"cut-in"``;
* **the standing tail** (``standing_tail=True``, the flowpipe ends standing): the lemma of
  docs/roads.md: every vehicle the ego is responsible for keeps ``clearance_m`` from the
  standing footprint over all later times when its reach region over ``[t_stop, inf)`` does
  (:meth:`NetworkSafetySpec.tail_region`); a responsible follower, by the follower rule's
  premise (it sees the standing ego at every later time and stops behind it).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from functools import cached_property
from typing import Any

import numpy as np
from shapely.geometry import Point, Polygon
from shapely.ops import unary_union

from reach import Flowpipe, Zonotope, ego_occupancy
from reach.errors import InvalidInputError
from rta.road_network import NetworkRoad
from rta.spec.network_prediction import (NetworkBounds, NetworkVehicle, _geometry_factors, _piece_shapes,
                                         _siblings, _start_lanes, _travel, vehicle_pieces)
from rta.spec.network_responsibility import (EgoSituation, follower_rule, lane_window, priority_rule)
from rta.spec.safety import SafetySpec, Verdict, Violation

__all__ = ["NetworkSafetySpec", "Verdict", "Violation"]

_CLOSE_M = 1e-5


@dataclass(frozen=True)
class NetworkSafetySpec:
    """phi_safe on ``road`` (see the module docstring).

    Attributes:
        road: the network road.
        rules: the straight spec whose ``clearance_m``, ``ego_brake_mps2`` and follower model
            (``follower_gap_required_m``) are read.
        bounds: the other vehicles' model (the prediction's; the tail region reads it).
        ego_length_m, ego_width_m: the ego's footprint.
        use_priority: also :func:`~rta.spec.network_responsibility.priority_rule` (the
            intersection's ``RegulatedRoad``; not measured yet).
        tail_reverse_m: how far a vehicle may roll back after the flowpipe's stop, over all later
            times (a premise: IDM reverses only while its front vehicle is within
            ``DISTANCE_WANTED`` = 10 m centre to centre, by at most what restores that gap).
    """

    road: NetworkRoad
    rules: SafetySpec = field(default_factory=SafetySpec)
    bounds: NetworkBounds = field(default_factory=NetworkBounds)
    ego_length_m: float = 5.0
    ego_width_m: float = 2.0
    use_priority: bool = False
    tail_reverse_m: float = 15.0

    def __post_init__(self) -> None:
        if not isinstance(self.road, NetworkRoad):
            raise InvalidInputError(f"NetworkSafetySpec: expected a NetworkRoad, got {type(self.road).__name__}")
        for name in ("ego_length_m", "ego_width_m", "tail_reverse_m"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or v < 0:
                raise InvalidInputError(f"NetworkSafetySpec: expected {name} finite and >= 0, got {v!r}")

    @property
    def clearance_m(self) -> float:
        return self.rules.clearance_m

    @cached_property
    def drivable(self) -> Any:
        """``road.drivable_inner`` with, for every pair of touching concentric side arcs (the
        ring's lanes), the inner polygon of their joint band (one ``CircularLane`` from the inner
        lane's inner edge to the outer's outer edge: the lenses the two inner polygons leave along
        the shared edge are in it), closed by 1e-5 m (the joints' slivers filled)."""
        import copy

        from rta.lane_polygons import lane_polygons
        bands = []
        for lid, ln in self.road.lanes.items():
            j = (lid[0], lid[1], lid[2] + 1)
            if ln.kind != "CircularLane" or j not in self.road.lanes or self.road.lane(j).kind != "CircularLane":
                continue
            a, b = ln.geometry, self.road.lane(j).geometry
            same = (np.allclose(a.center, b.center) and a.start_phase == b.start_phase
                    and a.end_phase == b.end_phase and a.direction == b.direction)
            gap = abs(b.radius - a.radius)
            if not same or gap > (ln.width_m + self.road.lane(j).width_m) / 2 + 1e-9:
                continue
            lo = min(a.radius - ln.width_m / 2, b.radius - self.road.lane(j).width_m / 2)
            hi = max(a.radius + ln.width_m / 2, b.radius + self.road.lane(j).width_m / 2)
            band = copy.deepcopy(a)  # the same arc, its radius and width the band's
            band.radius, band.width = (lo + hi) / 2, hi - lo
            bands.append(lane_polygons("CircularLane", band, ln.tolerance_m, f"{lid!r}+{j!r}")[1])
        return unary_union([self.road.drivable_inner, *bands]).buffer(_CLOSE_M).buffer(-_CLOSE_M)

    def footprint(self, Z: Zonotope) -> Polygon:
        """The ego's footprint over the set ``Z`` (``reach.ego_occupancy``'s polygon)."""
        return Polygon(ego_occupancy(Z, self.ego_length_m, self.ego_width_m).polygon_vertices())

    def situation(self, step_sets: Sequence[Zonotope], lane_priority: int | None = None) -> EgoSituation:
        hulls = [Z.interval_hull() for Z in step_sets]
        lo = np.array([np.asarray(h.lower, float)[:2] for h in hulls])
        hi = np.array([np.asarray(h.upper, float)[:2] for h in hulls])
        return EgoSituation(lo, hi, float(hulls[0].lower[3]), self.ego_length_m, self.ego_width_m, lane_priority)

    def responsible(self, v: NetworkVehicle, ego: EgoSituation) -> bool:
        """Whether ``v`` avoids the ego by highway-env's rules (then the ego need not keep clear)."""
        b = self.bounds
        if follower_rule(v, ego, self.road, self.rules.follower_gap_required_m,
                         position_error_m=b.position_error_m, speed_error_mps=b.speed_error_mps):
            return True
        return self.use_priority and priority_rule(v, ego, self.road)

    def behind_on_lane(self, v: NetworkVehicle, ego: EgoSituation) -> bool:
        """``v`` behind the ego in its own lane's window (it sees the ego): a clearance failure
        against it is the ego's cut-in."""
        if v.crashed or v.lane_index is None or tuple(v.lane_index) not in self.road.lanes:
            return False
        ln = self.road.lane(tuple(v.lane_index))
        win = lane_window(ln, ego.lo[:1], ego.hi[:1])
        return win.seen and ln.local_coordinates(np.array([v.x_m, v.y_m]))[0] < win.s_lo

    # ------------------------------------------------------------------ the standing tail
    def tail_region(self, v: NetworkVehicle, t_stop_s: float) -> Any:
        """A polygon holding ``v``'s footprint at every time from ``t_stop_s`` on: its lane pieces
        (:func:`~rta.spec.network_prediction.vehicle_pieces`) from its lowest travel at the stop
        less ``tail_reverse_m`` to every lane the graph reaches, lane changes unbounded in number
        (each into ``lane_change_targets``, within the band on the lane entered), the heading bound
        over the speeds ``[-reverse, speed_max]``. A crashed vehicle: its slide (``v0 min(t, 1 s)``)."""
        b, road = self.bounds, self.road
        if v.crashed:
            from rta.spec.network_prediction import _crashed_windows
            return _crashed_windows(v, b, np.array([0.0, max(t_stop_s, 1.0) + 1.0]))[0]
        p_lo, _ = _travel(v, b, np.array([0.0, max(t_stop_s, 1e-6)]))
        lo = float(min(p_lo)) - self.tail_reverse_m
        total = sum(ln.length_m for ln in road.lanes.values()) + 10.0
        starts = _start_lanes(v, road, b, _siblings(road))
        g = _geometry_factors(road, b)
        v_hi = max(b.speed_max_mps, v.speed_mps + b.speed_error_mps)
        pieces = vehicle_pieces(v, road, b, 0.0, math.inf, (lo, total, 1e3), starts, g, v_hi)
        ang = np.linspace(0.0, 2 * math.pi, 32, endpoint=False)
        cap = Polygon(np.array([v.x_m, v.y_m]) + 2 * (total + 50.0) * np.column_stack([np.cos(ang), np.sin(ang)]))
        speeds = (-b.reverse_speed_max_mps, v_hi)
        shapes = [s for lid, pc in pieces.items() for s in _piece_shapes(v, road.lane(lid), pc, b, cap, speeds)]
        return unary_union(shapes)

    # ------------------------------------------------------------------ the check
    def check(self, flowpipe: Flowpipe, vehicles: Sequence[NetworkVehicle], prediction: Sequence[Sequence[Any]],
              *, standing_tail: bool = False, obstacles: Sequence[Any] = (), lane_priority: int | None = None,
              tail_regions: Sequence[Any] | None = None, prediction_times: Sequence[float] | None = None) -> Verdict:
        """Whether every step set of ``flowpipe`` is in phi_safe on the network (module docstring)
        against ``vehicles`` and their ``prediction`` (per vehicle, per window ``[t_k, t_{k+1}]``
        of ``prediction_times``, by default ``flowpipe.times_s``, which they must cover:
        :func:`~rta.spec.network_prediction.predict_on_network` at those times; a step is checked
        against the window holding its time), and the static ``obstacles`` (shapely polygons). Returns the earliest violation:
        step, time, vehicle (index into ``vehicles``; ``len(vehicles) + m`` for obstacle ``m``;
        -1 the road), kind ``off-road``, ``clearance``, ``cut-in`` or ``standing`` (the tail,
        reported at the last step). ``tail_regions``: :meth:`tail_region` per vehicle, when the
        caller has them (they depend on the vehicles and the stop time only)."""
        if not isinstance(flowpipe, Flowpipe):
            raise InvalidInputError(f"NetworkSafetySpec.check: expected a reach.Flowpipe, got {type(flowpipe).__name__}")
        sets = list(flowpipe.step_sets)
        times = np.asarray(flowpipe.times_s, dtype=float)
        pt = times if prediction_times is None else np.asarray(prediction_times, dtype=float)
        n_win = len(pt) - 1
        if n_win < 1 or pt[0] > times[0] + 1e-9 or pt[-1] < times[-1] - 1e-9:
            raise InvalidInputError(f"NetworkSafetySpec.check: expected prediction times covering the flowpipe's "
                                    f"[{times[0]}, {times[-1]}], got [{pt[0]}, {pt[-1]}]")
        win = np.clip(np.searchsorted(pt, times, side="right") - 1, 0, n_win - 1)
        if len(prediction) != len(vehicles) or any(len(p) != n_win for p in prediction):
            raise InvalidInputError(
                f"NetworkSafetySpec.check: expected a prediction per vehicle ({len(vehicles)}) with one polygon "
                f"per window of the prediction times ({n_win}), got {[len(p) for p in prediction]}")
        c = self.clearance_m
        polys = [self.footprint(Z) for Z in sets]
        first: Violation | None = None
        # R1: the footprint in the drivable area
        for j, P in enumerate(polys):
            if not self.drivable.contains(P):
                over = max(Point(p).distance(self.drivable) for p in np.asarray(P.exterior.coords))
                first = Violation(j, float(times[j]), -1, "off-road", -float(over), 0.0)
                break
        horizon = first.step if first is not None else len(sets)
        ego = self.situation(sets, lane_priority)
        resp = [self.responsible(v, ego) for v in vehicles]
        n = 0
        for i, v in enumerate(vehicles):
            n += 1
            if resp[i]:
                # a follower avoids the ego from now on; the two must not overlap now
                if horizon > 0 and polys[0].distance(_footprint(v)) <= 0.0:
                    first = Violation(0, float(times[0]), i, "clearance", 0.0, 0.0)
                    horizon = 0
                continue
            kind = "cut-in" if self.behind_on_lane(v, ego) else "clearance"
            for j in range(horizon):
                occ = prediction[i][int(win[j])]
                gap = polys[j].distance(occ)
                if gap < c:
                    first = Violation(j, float(times[j]), i, kind, float(gap), c)
                    horizon = j
                    break
        for m, ob in enumerate(obstacles):
            for j in range(horizon):
                gap = polys[j].distance(ob)
                if gap < c:
                    first = Violation(j, float(times[j]), len(vehicles) + m, "clearance", float(gap), c)
                    horizon = j
                    break
        if first is None and standing_tail:
            first = self._standing(polys[-1], len(sets) - 1, float(times[-1]), vehicles, resp, tail_regions)
        return Verdict(first is None, first, n + len(obstacles))

    def _standing(self, final: Polygon, step: int, t_stop: float, vehicles: Sequence[NetworkVehicle],
                  resp: Sequence[bool], tail_regions: Sequence[Any] | None) -> Violation | None:
        """The standing tail (the lemma of docs/roads.md): each vehicle the ego is responsible for,
        its reach over all later times clear of the standing footprint by ``clearance_m``."""
        c = self.clearance_m
        for i, v in enumerate(vehicles):
            if resp[i]:
                continue
            region = tail_regions[i] if tail_regions is not None else self.tail_region(v, t_stop)
            gap = final.distance(region)
            if gap < c:
                return Violation(step, t_stop, i, "standing", float(gap), c)
        return None


def _footprint(v: NetworkVehicle) -> Polygon:
    from rta.spec.network_premises import footprint_corners
    return Polygon(footprint_corners(v.x_m, v.y_m, v.heading_rad, v.length_m, v.width_m))
