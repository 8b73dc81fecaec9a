"""What the premise check reads of one observed world (:class:`_Scene`, memoised per world):
the lanes the ego is seen in, whether a vehicle is directly ahead of the ego in a lane, and
from these whether the declared model lets a vehicle leave its band toward a side
(:func:`_may_enter`). Used by :mod:`rta.spec.premises` and its screen."""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

from rta.spec.premise_types import _TOL
from rta.world import WorldState

if TYPE_CHECKING:
    from rta.spec.premise_types import Expectation
    from rta.spec.safety import SafetySpec


def _seen_lanes(world: WorldState, spec: SafetySpec, seen_m: float) -> frozenset[int]:
    """The lanes the ego occupies and is seen in by a deciding vehicle: its footprint overlaps
    the lane and its centre is within ``seen_m`` of the lane's centre (highway-env's
    ``neighbour_vehicles``: ``on_lane`` with a 1 m margin)."""
    ego = world.ego
    return frozenset(ln for ln in spec.lanes_covered(ego.y_m - ego.width_m / 2, ego.y_m + ego.width_m / 2)
                     if abs(ego.y_m - spec.lane_center(ln)) <= seen_m)


def _directly_ahead(world: WorldState, i: int, spec: SafetySpec, lane: int) -> bool:
    """Whether vehicle ``i`` entering ``lane`` would be directly ahead of the ego there (its
    front past the ego's rear, no other vehicle between): the position MOBIL refuses while the
    ego moves."""
    return _scene(world, spec).directly_ahead(i, lane)


class _Scene:
    """What the premise functions read of one observed world, memoised: each other vehicle's
    lane (``spec.lane_of``), the directly-ahead verdicts, the lanes the ego is seen in. A
    world is immutable: the last one's scene serves every call on it (the check against each
    prediction, the prior)."""

    __slots__ = ("world", "spec", "_ahead_x", "_seen")

    def __init__(self, world: WorldState, spec: SafetySpec) -> None:
        self.world, self.spec = world, spec
        self._ahead_x: dict[int, float] | None = None
        self._seen: dict[float, frozenset[int]] = {}

    def seen(self, seen_m: float) -> frozenset[int]:
        got = self._seen.get(seen_m)
        if got is None:
            got = self._seen[seen_m] = _seen_lanes(self.world, self.spec, seen_m)
        return got

    def directly_ahead(self, i: int, lane: int) -> bool:
        """:func:`_directly_ahead`: no vehicle ``q`` in ``lane`` with ``ego.x < q.x < o.x`` is
        the nearest vehicle ahead of the ego in that lane not being before ``o`` (``q = o``
        never is: the inequality is strict)."""
        world = self.world
        o, ego = world.others[i], world.ego
        if o.x_m + o.length_m / 2 <= ego.x_m - ego.length_m / 2:
            return False
        if self._ahead_x is None:
            nearest: dict[int, float] = {}
            lane_of = self.spec.lane_of
            ex = ego.x_m
            for q in world.others:
                if ex < q.x_m:
                    ln = lane_of(q.y_m)
                    if q.x_m < nearest.get(ln, math.inf):
                        nearest[ln] = q.x_m
            self._ahead_x = nearest
        return not self._ahead_x.get(lane, math.inf) < o.x_m


_last_scene: list[_Scene] = []


def _scene(world: WorldState, spec: SafetySpec) -> _Scene:
    """The scene of ``world`` under ``spec``: the last one made when it is the same world."""
    if _last_scene and _last_scene[0].world is world and _last_scene[0].spec is spec:
        return _last_scene[0]
    sc = _Scene(world, spec)
    _last_scene[:] = [sc]
    return sc


def _may_enter(world: WorldState, i: int, k: int, spec: SafetySpec, expected: Expectation, side: int,
               j: int | None = None, scene: _Scene | None = None) -> bool:
    """Whether the declared model lets vehicle ``i`` (``k`` in the expectation) start a change
    toward ``side`` (-1: lower y, +1: higher y) beyond its band: an allowed interval reaches past
    the band there, and the lane there is not one the ego occupies with ``i`` directly ahead of
    it (``"cut-in"``). So the side toward the ego's lane is always checked for a vehicle ahead
    of the ego: a vehicle that reverses in the middle of a change swings its front to the side
    away from the lane it steers to (``steering_control``'s heading command changes sign with
    the speed), outside the model, and is reported. ``j``: the prediction's column; the lane
    that its occupancy's edge lies in counts too (an occupancy nested in an earlier
    certificate's, :class:`Prior`, may stop short of a lane its band covers)."""
    p = expected.prediction
    band = p.bands[k]
    edge = band[0] if side < 0 else band[1]
    if not any((a < edge - _TOL) if side < 0 else (b > edge + _TOL) for a, b in expected.y_allowed[k][1:]):
        return False
    ego_lanes = expected.ego_lanes
    sc = _scene(world, spec) if scene is None else scene
    ahead = [lane for lane in ego_lanes if sc.directly_ahead(i, lane)]
    if not ahead:
        return True  # (no lane there can be one: the lanes need not be looked up)
    lanes = {spec.lane_of(edge + side * spec.lane_width_m / 2)}
    if j is not None:
        lanes.add(spec.lane_of(float(p.occ_lo[k, j, 1] if side < 0 else p.occ_hi[k, j, 1])))
    return lanes.isdisjoint(ahead)
