"""What the premise check reads of one observed world (:class:`_Scene`, memoised per world):
the lanes the ego is seen in, whether a vehicle is directly ahead of the ego in a lane, and
from these whether the declared model lets a vehicle leave its band toward a side
(:func:`_may_enter`). Used by :mod:`rta.spec.premises` and its screen."""

from __future__ import annotations

import itertools
import math
from typing import TYPE_CHECKING

import numpy as np

from rta.spec.premise_types import _TOL, _memo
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

    __slots__ = ("world", "spec", "_ahead_x", "_seen", "_state", "_ahead", "_ids", "_match")

    def __init__(self, world: WorldState, spec: SafetySpec) -> None:
        self.world, self.spec = world, spec
        self._ahead_x: dict[int, float] | None = None
        self._seen: dict[float, frozenset[int]] = {}
        self._state: np.ndarray | None = None
        self._ahead: dict[int, np.ndarray] = {}
        self._ids: tuple[list[int], bool] | None = None
        self._match: dict[int, tuple] = {}  # id(expectation) -> (expectation, pairs, violations)

    def state(self) -> np.ndarray:
        """Every other vehicle's ``(x, y, heading, speed, length, width)``, shape ``(n, 6)``."""
        if self._state is None:
            self._state = np.array([(o.x_m, o.y_m, o.heading_rad, o.speed_mps, o.length_m, o.width_m)
                                    for o in self.world.others], dtype=float).reshape(-1, 6)
        return self._state

    def ids(self) -> tuple[list[int], bool]:
        """The others' identities and whether they are usable for matching (all set, unique)."""
        if self._ids is None:
            now = [o.vehicle_id for o in self.world.others]
            self._ids = (now, all(v >= 0 for v in now) and len(set(now)) == len(now))
        return self._ids

    def ahead(self, lane: int) -> np.ndarray:
        """:meth:`directly_ahead` of every other vehicle in ``lane`` at once (bool, shape ``(n,)``)."""
        got = self._ahead.get(lane)
        if got is None:
            st = self.state()
            ego = self.world.ego
            x = st[:, 0]
            past = ~(x + st[:, 4] / 2 <= ego.x_m - ego.length_m / 2)
            got = self._ahead[lane] = past & ~(self._nearest().get(lane, math.inf) < x)
        return got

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
        return not self._nearest().get(lane, math.inf) < o.x_m

    def _nearest(self) -> dict[int, float]:
        """Per lane, the x of the nearest vehicle ahead of the ego's centre."""
        if self._ahead_x is None:
            nearest: dict[int, float] = {}
            lane_of = self.spec.lane_of
            ex = self.world.ego.x_m
            for q in self.world.others:
                if ex < q.x_m:
                    ln = lane_of(q.y_m)
                    if q.x_m < nearest.get(ln, math.inf):
                        nearest[ln] = q.x_m
            self._ahead_x = nearest
        return self._ahead_x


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


#: the allowed intervals a vehicle has at most (its band, a lane below and one above it): the
#: width of :func:`_expected_arrays`' rows (a vehicle with more widens them)
_WIDTH = 3


def _interval_row(band: tuple[float, float], ivals: tuple[tuple[float, float], ...], m: int = _WIDTH) -> list[float]:
    """One vehicle's row of :func:`_expected_arrays`: its band, its allowed intervals' ``a - _TOL``
    and ``b + _TOL`` (NaN past its own, up to ``m``), and whether one reaches past the band's
    lower / upper edge (1.0 or 0.0)."""
    m = max(m, len(ivals))  # (a longer row than the caller's: _expected_arrays makes them again)
    lo, hi = band[0] - _TOL, band[1] + _TOL
    a_row, b_row = [math.nan] * m, [math.nan] * m
    ext_lo = ext_hi = 0.0
    for c, (a, b) in enumerate(ivals):
        a_row[c], b_row[c] = a - _TOL, b + _TOL
        if c and a < lo:
            ext_lo = 1.0
        if c and b > hi:
            ext_hi = 1.0
    return [band[0], band[1], *a_row, *b_row, ext_lo, ext_hi]


def _expected_arrays(expected: Expectation, rows: list[list[float]] | None = None) -> dict:
    """What the check reads of ``expected`` at every observation, made once per expectation
    (its ``_memo``; ``rows``: each vehicle's :func:`_interval_row`, where the caller has them):
    ``bands`` (n, 2); ``a_lo``/``b_hi``, shape (n, m): each allowed interval's ``a - _TOL`` and
    ``b + _TOL`` (NaN past a vehicle's intervals: no comparison holds); ``ext_lo``/``ext_hi``:
    whether an allowed interval reaches past the band's lower / upper edge
    (:func:`_may_enter`'s first test); ``where``: each identity's index, ``None`` when the
    identities cannot match (:func:`~rta.spec.premises._match`)."""
    memo = _memo(expected)
    got = memo.get("arrays")
    if got is None:
        m = _WIDTH
        if rows is None or any(len(r) != 2 * m + 4 for r in rows):
            bands = expected.prediction.bands
            m = max([_WIDTH, *(len(iv) for iv in expected.y_allowed)])
            rows = [_interval_row(bands[k], ivals, m) for k, ivals in enumerate(expected.y_allowed)]
        w = 2 * m + 4
        arr = np.fromiter(itertools.chain.from_iterable(rows), dtype=float, count=len(rows) * w).reshape(len(rows), w)
        then = expected.ids
        ok = len(then) == expected.n_others and all(v >= 0 for v in then) and len(set(then)) == len(then)
        got = memo["arrays"] = {
            "bands": arr[:, :2], "a_lo": arr[:, 2:2 + m], "b_hi": arr[:, 2 + m:2 + 2 * m],
            "ext_lo": arr[:, 2 + 2 * m] > 0.5, "ext_hi": arr[:, 3 + 2 * m] > 0.5,
            "where": {v: j for j, v in enumerate(then)} if ok else None}
    return got
