"""Any road: the lanes of a highway-env ``RoadNetwork`` as a value (:class:`NetworkRoad`), their
curvilinear coordinates, the lane graph, and the drivable area as sound polygons.

This is the foundation for curved roads; the shield still models only the straight road of
:class:`rta.road.Road` (``rta.highway.adapter.road_from_env`` refuses every other network, and
docs/roads.md says what the spec, the prediction and the backup need next).

Each lane keeps a deep copy of its highway-env lane object (:attr:`NetworkLane.geometry`), so its
coordinates are highway-env's own numbers (``position``, ``local_coordinates``, ``heading_at``,
``width_at``) and the road is usable after the environment is gone. Only highway-env's lane
classes ``StraightLane``, ``SineLane``, ``CircularLane``, ``PolyLaneFixedWidth`` and ``PolyLane``
are read, by exact class (a subclass may change the geometry); any other is refused naming the
lane and its class.

On-road, as highway-env decides it and as the polygons relate to it: ``Vehicle.on_road`` is
``self.lane.on_lane(self.position)``, with ``self.lane`` the lane closest to the vehicle's centre
(``RoadNetwork.get_closest_lane_index``, a distance weighted with the heading); ``lane.on_lane``
holds where ``|lat| <= width_at(lon) / 2`` and ``-VEHICLE_LENGTH <= lon < length +
VEHICLE_LENGTH`` (5 m beyond either end). It reads the centre point only, never the footprint. The
lane region here is the stricter ``0 <= s <= length, |r| <= width(s) / 2``: the INNER polygon lies
in it (so a centre in the inner drivable area is on-road for highway-env on that lane), the OUTER
polygon contains it; past a lane's ends highway-env's tolerance reaches further than the outer
polygon where no next lane continues it (:mod:`rta.lane_polygons` gives the margins).
"""

from __future__ import annotations

import copy
from collections.abc import Mapping
from dataclasses import dataclass, field
from functools import cached_property
from typing import Any

import numpy as np
from shapely.ops import unary_union

from reach.errors import InvalidInputError
from rta.lane_polygons import lane_polygons

__all__ = ["LaneId", "NetworkLane", "NetworkRoad", "LANE_KINDS"]

LaneId = tuple[str, str, int]
#: the highway-env lane classes read (module ``highway_env.road.lane``)
LANE_KINDS = ("StraightLane", "SineLane", "CircularLane", "PolyLaneFixedWidth", "PolyLane")
_LANE_MODULE = "highway_env.road.lane"
#: highway-env's ``AbstractLane.VEHICLE_LENGTH``: a vehicle switches to the next lane once past
#: ``length - VEHICLE_LENGTH / 2`` (``after_end``)
_VEHICLE_LENGTH_M = 5.0


@dataclass(frozen=True, eq=False)
class NetworkLane:
    """One lane of the network: its id ``(from, to, index)``, class, length, width (``width_m`` at
    ``s = 0``; :meth:`width_at` for a ``PolyLane``, whose width varies), speed limit, line types
    (left, right), whether changing into it is forbidden, and its polygons."""

    lane_id: LaneId
    kind: str
    length_m: float
    width_m: float
    speed_limit_mps: float | None
    line_types: tuple[int, ...]
    forbidden: bool
    geometry: Any = field(repr=False)
    tolerance_m: float = 0.05

    def position(self, s_m: float, r_m: float) -> np.ndarray:
        return np.asarray(self.geometry.position(s_m, r_m), dtype=float)

    def local_coordinates(self, xy: Any) -> tuple[float, float]:
        s, r = self.geometry.local_coordinates(np.asarray(xy, dtype=float))
        return float(s), float(r)

    def heading_at(self, s_m: float) -> float:
        return float(self.geometry.heading_at(s_m))

    def width_at(self, s_m: float) -> float:
        return float(self.geometry.width_at(s_m))

    def distance(self, xy: Any) -> float:
        """highway-env's L1 distance of a point to the lane (``AbstractLane.distance``)."""
        return float(self.geometry.distance(np.asarray(xy, dtype=float)))

    @cached_property
    def _polygons(self) -> tuple[Any, Any]:
        return lane_polygons(self.kind, self.geometry, self.tolerance_m, repr(self.lane_id))

    @property
    def outer(self) -> Any:
        """A polygon containing the lane's region (every chord error bounded outward)."""
        return self._polygons[0]

    @property
    def inner(self) -> Any:
        """A polygon contained in the lane's region."""
        return self._polygons[1]


def _read_lane(lane_id: LaneId, lane: Any, tolerance_m: float, where: str) -> NetworkLane:
    cls = type(lane)
    if cls.__module__ != _LANE_MODULE or cls.__name__ not in LANE_KINDS:
        raise InvalidInputError(
            f"{where}: expected every lane one of highway-env's {', '.join(LANE_KINDS)}, got lane {lane_id!r}: "
            f"{cls.__module__}.{cls.__qualname__}"
        )
    geometry = copy.deepcopy(lane)
    limit = getattr(lane, "speed_limit", None)
    return NetworkLane(
        lane_id=lane_id,
        kind=cls.__name__,
        length_m=float(lane.length),
        width_m=float(lane.width_at(0.0)),
        speed_limit_mps=None if limit is None else float(limit),
        line_types=tuple(int(t) for t in (lane.line_types or ())),
        forbidden=bool(getattr(lane, "forbidden", False)),
        geometry=geometry,
        tolerance_m=tolerance_m,
    )


@dataclass(frozen=True, eq=False)
class NetworkRoad:
    """Every lane of a highway-env road network, by id, with the graph highway-env's vehicles
    move on: :meth:`successors` (the lanes a vehicle may take at a lane's end), :meth:`side_lanes`
    (highway-env's ``RoadNetwork.side_lanes``), :meth:`lane_change_targets` (those a lane change
    may enter) and :meth:`reachable_lanes`."""

    lanes: Mapping[LaneId, NetworkLane]
    #: the road segments' lane counts, by ``(from, to)``
    segments: Mapping[tuple[str, str], int]
    tolerance_m: float = 0.05

    @classmethod
    def from_network(cls, network: Any, *, tolerance_m: float = 0.05,
                     where: str = "NetworkRoad.from_network") -> NetworkRoad:
        """Read a highway-env ``RoadNetwork`` (its ``graph``: from node -> to node -> lanes)."""
        graph = getattr(network, "graph", None)
        if not isinstance(graph, Mapping):
            raise InvalidInputError(f"{where}: expected a highway-env RoadNetwork (with a graph dict), got "
                                    f"{type(network).__name__}")
        lanes, segments = {}, {}
        for _from, tos in graph.items():
            for _to, segment in tos.items():
                segments[(_from, _to)] = len(segment)
                for i, lane in enumerate(segment):
                    lanes[(_from, _to, i)] = _read_lane((_from, _to, i), lane, tolerance_m, where)
        if not lanes:
            raise InvalidInputError(f"{where}: expected a road network with at least one lane, got none")
        return cls(lanes, segments, tolerance_m)

    @classmethod
    def from_env(cls, env: Any, *, tolerance_m: float = 0.05) -> NetworkRoad:
        """Read a reset highway-env environment's road network."""
        from rta.highway.network import road_network  # the adapter reads the environment

        return cls.from_network(road_network(env, where="NetworkRoad.from_env"), tolerance_m=tolerance_m,
                                where="NetworkRoad.from_env")

    def lane(self, lane_id: LaneId) -> NetworkLane:
        got = self.lanes.get(tuple(lane_id))  # type: ignore[arg-type]
        if got is None:
            raise InvalidInputError(f"NetworkRoad: expected a lane id of this road (from, to, index), got {lane_id!r}")
        return got

    def kinds(self) -> dict[str, int]:
        """How many lanes of each class."""
        out: dict[str, int] = {}
        for ln in self.lanes.values():
            out[ln.kind] = out.get(ln.kind, 0) + 1
        return out

    # --- the lane graph ------------------------------------------------------------------------

    def side_lanes(self, lane_id: LaneId) -> tuple[LaneId, ...]:
        """highway-env's ``RoadNetwork.side_lanes``: the same ``(from, to)``, index - 1 and + 1
        where they exist (forbidden lanes included)."""
        _from, _to, i = self.lane(lane_id).lane_id
        n = self.segments[(_from, _to)]
        return tuple((_from, _to, j) for j in (i - 1, i + 1) if 0 <= j < n)

    def lane_change_targets(self, lane_id: LaneId) -> tuple[LaneId, ...]:
        """The side lanes a lane change may enter: MOBIL (``IDMVehicle.change_lane_policy``) and
        the meta-actions (``ControlledVehicle.act``) take a side lane only where
        ``lane.is_reachable_from(position)``, which is False on a forbidden lane."""
        return tuple(j for j in self.side_lanes(lane_id) if not self.lanes[j].forbidden)

    def _closest_on(self, segment: tuple[str, str], xy: np.ndarray) -> int:
        """``RoadNetwork.next_lane_given_next_road``'s pick on a road of another lane count: the
        lane of least ``distance`` (the first on a tie, as ``min`` does)."""
        n = self.segments[segment]
        return min(range(n), key=lambda j: self.lanes[(*segment, j)].distance(xy))

    @cached_property
    def _successors(self) -> dict[LaneId, tuple[LaneId, ...]]:
        out: dict[LaneId, tuple[LaneId, ...]] = {}
        for lid, ln in self.lanes.items():
            _from, _to, i = lid
            got: list[LaneId] = []
            for seg, count in self.segments.items():
                if seg[0] != _to:
                    continue
                if count == self.segments[(_from, _to)]:
                    picks = {i}
                else:  # the pick at every point where the switch may happen (after_end onwards)
                    s_end = ln.length_m
                    picks = {self._closest_on(seg, ln.position(s, 0.0))
                             for s in np.linspace(max(s_end - _VEHICLE_LENGTH_M / 2, 0.0), s_end, 6)}
                got.extend((*seg, j) for j in sorted(picks))
            out[lid] = tuple(got)
        return out

    def successors(self, lane_id: LaneId) -> tuple[LaneId, ...]:
        """The lanes a vehicle at the end of ``lane_id`` may continue on (highway-env's
        ``RoadNetwork.next_lane``, any route): on every road leaving the lane's end node, the
        same index where that road has as many lanes, else the lane closest to the vehicle's
        projected position, taken over the centre line from ``length - VEHICLE_LENGTH / 2``
        (where ``ControlledVehicle.follow_road`` switches) to the end. Routes whose entries name
        a lane index (``plan_route_to`` leaves it ``None``) may pick any other; empty at a dead
        end (highway-env keeps the vehicle on its lane)."""
        return self._successors[self.lane(lane_id).lane_id]

    def reachable_lanes(self, lane_id: LaneId, depth: int) -> frozenset[LaneId]:
        """Every lane a vehicle on ``lane_id`` may be on after at most ``depth`` transitions (a
        lane change into :meth:`lane_change_targets` or a switch to a :meth:`successors` lane,
        each one transition) when its route is unknown; ``lane_id`` itself included."""
        if isinstance(depth, bool) or not isinstance(depth, int) or depth < 0:
            raise InvalidInputError(f"NetworkRoad.reachable_lanes: expected depth an int >= 0, got {depth!r}")
        start = self.lane(lane_id).lane_id
        seen, frontier = {start}, {start}
        for _ in range(depth):
            nxt = {j for k in frontier for j in (*self.lane_change_targets(k), *self.successors(k))} - seen
            if not nxt:
                break
            seen |= nxt
            frontier = nxt
        return frozenset(seen)

    # --- the drivable area ---------------------------------------------------------------------

    @cached_property
    def drivable_outer(self) -> Any:
        """The union of the lanes' outer polygons: contains every lane's region."""
        return unary_union([ln.outer for ln in self.lanes.values()])

    @cached_property
    def drivable_inner(self) -> Any:
        """The union of the lanes' inner polygons: contained in the union of the lanes' regions."""
        return unary_union([ln.inner for ln in self.lanes.values()])
