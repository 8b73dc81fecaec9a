"""Who caused a collision: the spec's responsibility rules applied to the vehicle the ego hit
(:func:`ego_caused`; docs/assumptions.md, "Who caused a collision").

* the vehicle hit (:func:`vehicle_hit`): the crashed one whose footprint touches the ego's
  after the step, the nearest, newly crashed before crashed already;
* the ego moving backwards (slower than ``-REVERSING_MPS``) is responsible;
* R2 for a vehicle ahead or beside (off-centre and reversing ones included) unless the ego
  stood or kept its lane band while the other moved into it;
* R3 at the ego's entry into the follower's lane (the follower's RSS gap at the decision
  before the entry).

Imports nothing of the environment: the shield's collision report can read it directly.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from rta.world import VehicleState, WorldState

__all__ = ["REVERSING_MPS", "ego_caused", "vehicle_hit"]


#: a speed below ``-REVERSING_MPS`` is moving backwards, ``|v| <= REVERSING_MPS`` is standing: a
#: float that should be 0 (the ego reads -7e-19 m/s after the backup's stop) is neither sign
REVERSING_MPS = 1e-6
#: a crashed vehicle whose footprint is within this of the ego's after the step touched it
#: (highway-env's impact separates the two footprints to about touching)
_TOUCH_M = 1.0
_EPS_M = 1e-6


def _y_extent(v: VehicleState) -> tuple[float, float]:
    ys = v.corners()[:, 1]
    return float(ys.min()), float(ys.max())


def _x_extent(v: VehicleState) -> tuple[float, float]:
    xs = v.corners()[:, 0]
    return float(xs.min()), float(xs.max())


def _lanes(v: VehicleState, spec: Any) -> set[int]:
    """The lanes ``v``'s footprint overlaps."""
    return spec.lanes_covered(*_y_extent(v))


def _counterpart(world: WorldState, i: int, ref: VehicleState) -> VehicleState | None:
    """Vehicle ``i`` of a later world (``ref``) in ``world``: by its ``vehicle_id`` where both
    carry one, else by index (highway-env keeps ``road.vehicles`` in order)."""
    vid = getattr(ref, "vehicle_id", -1)
    if vid is not None and vid >= 0:
        for o in world.others:
            if getattr(o, "vehicle_id", -1) == vid:
                return o
    return world.others[i] if i < len(world.others) else None


def _vehicle_hit(before: WorldState, after: WorldState) -> int | None:
    """The vehicle the ego hit: the crashed one (at ``after``) whose footprint is nearest the
    ego's, among those touching it, a newly crashed one before one crashed already at
    ``before`` (standing crashed and untouched, it is not the one hit)."""
    crashed = [i for i, o in enumerate(after.others) if o.crashed]
    if not crashed:
        return None
    gap = {i: after.ego.gap_m(after.others[i]) for i in crashed}
    new = [i for i in crashed if not getattr(_counterpart(before, i, after.others[i]), "crashed", False)]
    touching = [i for i in crashed if gap[i] <= _TOUCH_M]
    pool = [i for i in new if i in touching] or touching or new or crashed
    return min(pool, key=lambda i: (gap[i], i))


def _ahead_or_beside_caused(e0: VehicleState, e1: VehicleState, o0: VehicleState, o1: VehicleState,
                            spec: Any) -> bool:
    """R2 for a vehicle whose front was not behind the ego's rear at the decision: the ego is
    responsible (off-centre, lane-changing and reversing leaders and vehicles beside included),
    unless it stood (the other backed or turned into it) or kept its lane band while the other
    moved into it: a vehicle outside the band at the decision that entered it within the step,
    or, side by side, the one of the two that moved more toward the other."""
    if abs(e1.speed_mps) <= REVERSING_MPS:
        return False
    c = spec.lane_center(spec.lane_of(e0.y_m))
    lo, hi = c - spec.lane_width_m / 2, c + spec.lane_width_m / 2
    ey0 = _y_extent(e0)
    s = 1.0 if o0.y_m >= e0.y_m else -1.0  # the other's side
    edge1 = _y_extent(e1)[1] if s > 0 else _y_extent(e1)[0]  # the ego's edge on that side
    in_band = ey0[0] >= lo - _EPS_M and ey0[1] <= hi + _EPS_M and s * (edge1 - c) <= spec.lane_width_m / 2 + _EPS_M
    if not in_band:
        return True  # the ego left its lane band (or was not in one): R2
    oy0 = _y_extent(o0)
    outside0 = oy0[0] >= hi - _EPS_M or oy0[1] <= lo + _EPS_M
    oy1 = _y_extent(o1)
    inside1 = oy1[0] < hi and oy1[1] > lo
    if outside0 and inside1:
        return False  # it turned into the lane-keeping ego's band within the step
    ox0, ex0 = _x_extent(o0), _x_extent(e0)
    beside = ox0[0] < ex0[1] and ex0[0] < ox0[1]
    if beside:
        d_e = s * (e1.y_m - e0.y_m)  # lateral motion toward each other over the step
        d_o = -s * (o1.y_m - o0.y_m)
        return not d_o > d_e + _EPS_M
    return True


def _follower_caused(seq: list[WorldState], i: int, spec: Any) -> bool:
    """R3 for a vehicle whose front was behind the ego's rear at the decision (``seq[-2]``;
    ``seq[-1]`` is the world after the step, the earlier ones the episode's decisions, oldest
    first): for each lane the two share after the step, the ego's entry into it (the last
    decision at which it did not occupy the lane; none seen: a lane it already occupies, the
    follower is responsible). The follower in that lane at the decision before the entry
    needed ``spec.follower_gap_required_m(v_f, v_e)`` behind the ego's rear then; less: the
    ego cut in, responsible. A follower that changed into the lane later is responsible."""
    e1, o1 = seq[-1].ego, seq[-1].others[i]
    shared = _lanes(e1, spec) & _lanes(o1, spec)
    for lane in sorted(shared):
        m = len(seq) - 1
        while m > 0 and lane in _lanes(seq[m - 1].ego, spec):
            m -= 1
        if m == 0:
            continue  # occupied by the ego in every world known: the follower is responsible
        w = seq[m - 1]
        f = _counterpart(w, i, o1)
        if f is None or lane not in _lanes(f, spec):
            continue  # the follower came into the lane after the ego
        gap = (w.ego.x_m - w.ego.length_m / 2) - (f.x_m + f.length_m / 2)
        if gap < spec.follower_gap_required_m(f.speed_mps, w.ego.speed_mps):
            return True
    return False


def _ego_caused(before: WorldState, after: WorldState, *, spec: Any = None,
                history: Sequence[WorldState] = ()) -> tuple[bool, int | None]:
    """Which vehicle the ego hit in the step from ``before`` to ``after``, and whether the
    ego is responsible for the collision under the spec's rules (``rta.spec.safety``).

    The vehicle hit: the crashed one whose footprint touches the ego's at ``after``, the
    nearest, newly crashed before crashed already (:func:`_vehicle_hit`); ``None`` (and
    responsible) when no other vehicle crashed. Then, in order:

    * the ego moving backwards (``speed < -REVERSING_MPS`` before or after) is responsible;
    * R2, the vehicle's front not behind the ego's rear at ``before``
      (:func:`_ahead_or_beside_caused`): the ego is responsible, unless it stood or kept its
      lane band while the other moved into it;
    * R3, the vehicle behind (:func:`_follower_caused`): the ego is responsible when it entered
      the lane they share without the follower's RSS gap at the entry, judged at the decision
      before it (``before`` when it entered within this step). ``history``: the episode's
      earlier decisions (oldest first), where an entry before this step is found; without
      them, a lane the ego occupied at ``before`` counts as one it already occupies.

    ``spec``: the road and R3's follower model (default ``SafetySpec()``, the Table II road).
    """
    from rta.spec import SafetySpec

    spec = SafetySpec() if spec is None else spec
    i = _vehicle_hit(before, after)
    if i is None:
        return True, None
    e0, e1 = before.ego, after.ego
    if e0.speed_mps < -REVERSING_MPS or e1.speed_mps < -REVERSING_MPS:
        return True, i  # the ego moving backwards is responsible for what is behind it
    o1 = after.others[i]
    o0 = _counterpart(before, i, o1) or o1
    if o0.x_m + o0.length_m / 2 > e0.x_m - e0.length_m / 2:
        return _ahead_or_beside_caused(e0, e1, o0, o1, spec), i
    return _follower_caused([*history, before, after], i, spec), i


vehicle_hit = _vehicle_hit
ego_caused = _ego_caused
