"""The other vehicles predicted once per world set: centre boxes, footprint boxes and speed
ranges at given times, under :class:`~rta.spec.assumptions.Assumptions`.

One prediction serves every spec check of a decision, the monitor's world boxes for an AC's
``command_set`` and the runtime premise check (:mod:`rta.spec.premises`). Per vehicle:

* its **band** (:func:`y_band`): a lane-keeping vehicle's lane (plus blind lanes);
  a changing vehicle's two bracketing lanes and the lane its heading points to (an aborted
  change, or a new decision past the midline);
* its **kinematic bound** (``reach.other_vehicle_reach_bounds``): acceleration in
  ``[accel_min, accel_max]``, speed ``>= 0``, motion along ``heading + beta`` with the slip of
  highway-env's ``steering_control``; a crashed vehicle by ``a = -v``;
* the **chain bound**: a vehicle may run into a vehicle ahead of it in its band, or back away
  from one standing close (IDM reverses below its jam distance): its centre stays above the
  lowest position any vehicle ahead in its band has reached so far, less
  ``chain_gap_max_m`` (measured: 12.15 m over reversing chains). Vehicles are processed from
  the front, so the bound composes along the chain (sound by induction, given each link);
* the **push**: a vehicle that runs into the one ahead pushes it at most to touching plus
  ``impact_push_s`` times its highest speed beyond its own highest position so far (processed
  from the back; highway-env's impact is half the overlap predicted over one 0.1 s sub-step);
* speeds in ``[-reverse_speed_max, ...]`` for a vehicle with someone ahead in its band.

Every bound is an over-approximation under the assumptions (docs/assumptions.md).

A decision asks for the prediction at many times (every flowpipe's sub-steps, the AC's world
boxes, the premise expectation, the standing tail's far value): a :class:`PredictionContext`
computes it once per (blind lanes, sub-step, start) on a shared grid and serves prefixes of it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from reach.occupancy import OtherVehicleBounds, other_vehicle_footprint_pad, other_vehicles_reach_bounds
from reach.solve import predict_kernels as _pk
from rta.road import Road
from rta.spec.assumptions import Assumptions
from rta.world import VehicleState, WorldSet

__all__ = ["OthersPrediction", "PredictionContext", "predict_others", "y_band", "blind_lanes", "GRID_SUBSTEPS",
           "STANDING_TAIL_S"]

#: one prediction over 8 s of 0.1 s sub-steps serves every flowpipe of a decision
GRID_SUBSTEPS = 80
#: the time at which the standing tail's far prediction is read (``SafetySpec.check``,
#: ``standing_tail``): every predicted lateral range has reached its lane band by then, and
#: from any time up to 10 s on, a lower x bound stays above the lower of its value then and
#: its value here (checked by ``proofs.po_stopped``)
STANDING_TAIL_S = 70.0


class _HasRoad(Protocol):
    @property
    def road(self) -> Road: ...


def _road(road: Road | _HasRoad) -> Road:
    return road if isinstance(road, Road) else road.road


@dataclass(frozen=True)
class OthersPrediction:
    """Predicted boxes of every other vehicle at ``times_s`` (index ``i`` = ``world.others[i]``).

    Attributes:
        times_s: shape (T,), relative to the decision.
        centre_lo, centre_hi: shape (n, T, 2): the centre's (x, y) box.
        occ_lo, occ_hi: shape (n, T, 2): the footprint's box.
        speed_lo, speed_hi: shape (n, T).
        bands: the centre band (y_lo, y_hi) of each vehicle.
        changing: whether each vehicle was taken as changing lanes.
        bounds: the reach-level bounds of each vehicle.
    """

    times_s: np.ndarray
    centre_lo: np.ndarray
    centre_hi: np.ndarray
    occ_lo: np.ndarray
    occ_hi: np.ndarray
    speed_lo: np.ndarray
    speed_hi: np.ndarray
    bands: tuple[tuple[float, float], ...]
    changing: tuple[bool, ...]
    bounds: tuple[OtherVehicleBounds, ...]


def y_band(road: Road, other: VehicleState, assumptions: Assumptions,
           blind_lanes: frozenset[int] | set[int] = frozenset()) -> tuple[tuple[float, float], bool]:
    """The band of ``other``'s centre over the horizon, and whether it may be changing
    lanes (its heading bound is then the lane-change one).

    ``blind_lanes``: lanes the ego's footprint may overlap while its centre is too far
    from them for a deciding vehicle to take it into account (:func:`blind_lanes`); a
    lane-keeping vehicle next to one may change into it, so its band covers that lane.
    """
    lane = road.lane_of(other.y_m)
    c = road.lane_center(lane)
    tol = assumptions.lane_tolerance_m + assumptions.position_error_m
    off = other.y_m - c
    thr = assumptions.lane_change_heading_threshold_rad
    changing = abs(other.heading_rad) > thr or abs(off) > assumptions.lane_tolerance_m
    lo, hi = c - tol, c + tol
    if other.crashed:
        # a crashed vehicle keeps its heading and travels at most |v0| * 1 s (a = -v)
        dy = (abs(other.speed_mps) + assumptions.speed_error_mps) * abs(math.sin(other.heading_rad))
        return (other.y_m - dy - assumptions.position_error_m, other.y_m + dy + assumptions.position_error_m), False
    elif changing:
        # MOBIL may abort a change (back to the lane it came from) or, past the midline,
        # decide again at once: the band keeps both lanes that bracket the centre and the
        # lane the heading points to
        lanes = {lane}
        if abs(off) > assumptions.lane_tolerance_m:
            lanes.add(road.lane_of(c + math.copysign(road.lane_width_m, off)))
        if abs(other.heading_rad) > thr:
            lanes.add(road.lane_of(c + math.copysign(road.lane_width_m, other.heading_rad)))
        for ln in lanes:
            ct = road.lane_center(ln)
            lo, hi = min(lo, ct - tol), max(hi, ct + tol)
    # a lane-keeping vehicle, or a changing one once in its target lane, may change into a
    # blind lane next to it
    for b in blind_lanes:
        if abs(b - lane) == 1:
            cb = road.lane_center(b)
            lo, hi = min(lo, cb - tol), max(hi, cb + tol)
            changing = True
    lo = min(lo, other.y_m - assumptions.position_error_m)
    hi = max(hi, other.y_m + assumptions.position_error_m)
    return (lo, hi), changing


def blind_lanes(road: Road, H_lo: np.ndarray, H_hi: np.ndarray, C_lo: np.ndarray, C_hi: np.ndarray,
                assumptions: Assumptions) -> frozenset[int]:
    """Lanes the ego's occupancy overlaps (rows of ``H_lo``/``H_hi``, the occupancy hulls'
    bounds, y in column 1) at a sub-step where its centre (``C_lo``/``C_hi``, the centre's
    bounds) may lie farther than ``lane_width/2 + lane_visibility_margin_m`` from that
    lane's centre: other vehicles deciding a lane change do not see the ego there."""
    far = road.lane_width_m / 2 + assumptions.lane_visibility_margin_m
    out: set[int] = set()
    if H_lo.shape[0] == 0:
        return frozenset(out)
    first, last = road.lanes_covered_ranges(H_lo[:, 1], H_hi[:, 1])
    c_lo, c_hi = np.asarray(C_lo[:, 1], dtype=float), np.asarray(C_hi[:, 1], dtype=float)
    for lane in range(int(first.min()), int(last.max()) + 1):
        at = (first <= lane) & (lane <= last)
        if not at.any():
            continue
        cl = road.lane_center(lane)
        d_lo, d_hi = np.abs(c_lo[at] - cl), np.abs(c_hi[at] - cl)
        if np.any(np.where(d_hi > d_lo, d_hi, d_lo) > far):  # Python's max(d_lo, d_hi), elementwise
            out.add(lane)
    return frozenset(out)


def prediction_grid(dt_s: float, substeps: int, t0_s: float = 0.0) -> np.ndarray:
    """The times a decision's shared prediction is computed at: ``substeps + 1`` sub-steps
    of ``dt_s`` from ``t0_s``, then :data:`STANDING_TAIL_S` (the standing tail's far value,
    read from the same prediction; a prediction at a time does not depend on later times)."""
    grid = t0_s + dt_s * np.arange(substeps + 1)
    return np.append(grid, STANDING_TAIL_S) if STANDING_TAIL_S > grid[-1] + 1e-9 else grid


def _prefix(p: OthersPrediction, T: int) -> OthersPrediction:
    return OthersPrediction(p.times_s[:T], p.centre_lo[:, :T], p.centre_hi[:, :T], p.occ_lo[:, :T], p.occ_hi[:, :T],
                            p.speed_lo[:, :T], p.speed_hi[:, :T], p.bands, p.changing, p.bounds)


def _close(a: np.ndarray, b: np.ndarray) -> bool:
    """``np.allclose(a, b, rtol=0, atol=1e-9)`` of two float arrays of one shape: its
    ``|a - b| <= atol + 0 * |b| & isfinite(b) | (a == b)`` is ``|a - b| <= 1e-9 | (a == b)`` (a
    non-finite ``b`` fails the first term unless equal), equal values first."""
    if bool((a == b).all()):
        return True
    with np.errstate(invalid="ignore"):
        return bool(((np.abs(a - b) <= 1e-9) | (a == b)).all())


class PredictionContext:
    """One decision's prediction of the others from one world set under one model, memoised.

    :meth:`prefix` answers the prediction at a flowpipe's times from one prediction per (blind
    lanes, sub-step, start) on :func:`prediction_grid` (``GRID_SUBSTEPS`` sub-steps, then
    :data:`STANDING_TAIL_S`) when the times are a prefix of it (a prediction at a time does not
    depend on the horizon), else computes it; :meth:`far` the footprint boxes at
    ``STANDING_TAIL_S`` (the standing tail's far value) from the same prediction. Asked with
    another world set or model, it computes without memoising (same bound, never a stale one).
    Kept for one decision: it replaces the id()-keyed dict the checks shared before.
    """

    def __init__(self, world_set: WorldSet, road: Road | _HasRoad, assumptions: Assumptions, *,
                 grid_substeps: int = GRID_SUBSTEPS) -> None:
        self.world_set = world_set
        self.road = _road(road)
        self.assumptions = assumptions
        self.grid_substeps = int(grid_substeps)
        self._grids: dict[tuple[frozenset[int], float, float], OthersPrediction] = {}
        self._far: dict[tuple[frozenset[int], bytes], tuple[np.ndarray, np.ndarray]] = {}
        #: (grid key, the times' bytes) -> (the grid's prediction, its prefix): a prefix served
        #: again while its grid is the one memoised (the check's answer depends on nothing else)
        self._served: dict[tuple[tuple[frozenset[int], float, float], bytes], tuple[OthersPrediction,
                                                                                  OthersPrediction]] = {}

    def serves(self, world_set: WorldSet, assumptions: Assumptions) -> bool:
        """Whether this context memoises predictions of ``world_set`` under ``assumptions``."""
        return world_set is self.world_set and (assumptions is self.assumptions or assumptions == self.assumptions)

    def prefix(self, times: np.ndarray, blind: frozenset[int], front: np.ndarray) -> OthersPrediction:
        """The prediction at ``times`` (increasing, from ``times[0]``), the blind-lane extension
        for the vehicles where ``front``."""
        ws, A = self.world_set, self.assumptions
        if times.shape[0] < 2:
            return predict_others(ws, self.road, A, times, blind_lanes=blind, blind_mask=front)
        dt = float(times[1] - times[0])
        key = (blind, round(dt, 12), float(times[0]))
        p = self._grids.get(key)
        T = times.shape[0]
        memo = (key, times.tobytes()) if times.dtype == np.float64 and times.ndim == 1 else None
        if p is not None and memo is not None:
            got = self._served.get(memo)
            if got is not None and got[0] is p:
                return got[1]
        if p is None or p.times_s.shape[0] < T or not _close(p.times_s[:T], times):
            grid = prediction_grid(dt, max(self.grid_substeps, T), float(times[0]))
            if not _close(grid[:T], times):
                return predict_others(ws, self.road, A, times, blind_lanes=blind, blind_mask=front)
            p = predict_others(ws, self.road, A, grid, blind_lanes=blind, blind_mask=front)
            self._grids[key] = p
        out = _prefix(p, T)
        if memo is not None:
            self._served[memo] = (p, out)
        return out

    def far(self, pred: OthersPrediction, blind: frozenset[int], front: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The footprint boxes ``(lo, hi)``, shape ``(n, 2)``, at ``STANDING_TAIL_S``: from the
        shared prediction ``pred`` was served from when it ends there, else from a prediction at
        ``[0, STANDING_TAIL_S]`` (memoised per blind lanes and mask)."""
        t = pred.times_s
        if t.shape[0] >= 2:
            hit = self._grids.get((blind, round(float(t[1] - t[0]), 12), float(t[0])))
            if hit is not None and abs(float(hit.times_s[-1]) - STANDING_TAIL_S) < 1e-9:
                return hit.occ_lo[:, -1], hit.occ_hi[:, -1]
        key = (blind, front.tobytes())
        got = self._far.get(key)
        if got is None:
            got = far_prediction(self.world_set, self.road, self.assumptions, blind, front)
            self._far[key] = got
        return got


def far_prediction(world_set: WorldSet, road: Road | _HasRoad, assumptions: Assumptions, blind: frozenset[int],
                   front: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The footprint boxes at ``STANDING_TAIL_S`` from a prediction at ``[0, STANDING_TAIL_S]``."""
    far = predict_others(world_set, road, assumptions, np.array([0.0, STANDING_TAIL_S]), blind_lanes=blind,
                         blind_mask=front)
    return far.occ_lo[:, 1], far.occ_hi[:, 1]


def predict_others(world_set: WorldSet, road: Road | _HasRoad, assumptions: Assumptions, times_s: np.ndarray, *,
                   blind_lanes: frozenset[int] = frozenset(), blind_mask: np.ndarray | None = None) -> OthersPrediction:
    """Predict every other vehicle of ``world_set`` at ``times_s`` (see the module docstring).

    Args:
        world_set: the measured world with its error boxes.
        road: the road (a :class:`~rta.road.Road`, or a spec that has one).
        assumptions: the model.
        times_s: increasing times >= 0 relative to the decision.
        blind_lanes: lanes a lane-keeping vehicle may change into unseen
            (:func:`blind_lanes`), applied to the vehicles where ``blind_mask``.

    Compiled (``reach.solve.predict_kernels``, equal to the last bit to the Python reference)
    while ``reach.solve.kernels`` is enabled.
    """
    f = _predict_others_compiled if _pk.active() else _predict_others_reference
    return f(world_set, road, assumptions, times_s, blind_lanes=blind_lanes, blind_mask=blind_mask)


def _predict_others_reference(world_set: WorldSet, road: Road | _HasRoad, assumptions: Assumptions,
                              times_s: np.ndarray, *, blind_lanes: frozenset[int] = frozenset(),
                              blind_mask: np.ndarray | None = None) -> OthersPrediction:
    """:func:`predict_others` in Python: the reference of the compiled path."""
    road = _road(road)
    A = assumptions
    world = world_set.nominal
    t = np.asarray(times_s, dtype=float).reshape(-1)
    n, T = len(world.others), t.shape[0]
    pe = max(world_set.position_error_m, A.position_error_m)
    se = max(world_set.speed_error_mps, A.speed_error_mps)
    c_lo = np.empty((n, T, 2))
    c_hi = np.empty((n, T, 2))
    o_lo = np.empty((n, T, 2))
    o_hi = np.empty((n, T, 2))
    v_lo = np.empty((n, T))
    v_hi = np.empty((n, T))
    bands: list[tuple[float, float]] = [(0.0, 0.0)] * n
    changing: list[bool] = [False] * n
    bnds: list[OtherVehicleBounds] = []
    for i, o in enumerate(world.others):
        blind = blind_lanes if (blind_mask is None or bool(blind_mask[i])) else frozenset()
        bands[i], changing[i] = y_band(road, o, A, blind)
    x0 = np.array([o.x_m for o in world.others])
    lane_lo = np.array([bands[i][0] - world.others[i].width_m / 2 for i in range(n)])
    lane_hi = np.array([bands[i][1] + world.others[i].width_m / 2 for i in range(n)])
    overlap = (lane_lo[:, None] <= lane_hi[None, :]) & (lane_hi[:, None] >= lane_lo[None, :])
    has_ahead = np.zeros(n, dtype=bool)
    states = np.empty((n, 4))
    for i, o in enumerate(world.others):
        b = A.bounds_for(
            bands[i], changing[i], o.length_m, o.width_m, crashed=o.crashed, lane_width_m=road.lane_width_m
        )
        heading = o.heading_rad if o.crashed else min(max(o.heading_rad, -b.heading_max_rad), b.heading_max_rad)
        states[i] = (o.x_m, o.y_m, heading, o.speed_mps)
        bnds.append(b)
    if n:
        c_lo[:], c_hi[:] = other_vehicles_reach_bounds(states, bnds, t, position_error_m=pe, speed_error_mps=se)
    # the chain, from the front: a vehicle's lowest x so far, less the chain gap, bounds every
    # vehicle behind it in an overlapping band (it runs into it, or backs away from it). The
    # ego (it never reverses: the monitor limits its braking to a stop) is ahead of those
    # behind it in any lane. Every vehicle ahead is final when one is reached, so its running
    # minimum (``low``) is taken once.
    ego_low = np.full(T, float(world_set.ego_set.lower[0]) - A.chain_gap_max_m)
    lengths = np.array([o.length_m for o in world.others])
    crashed = np.array([o.crashed for o in world.others], dtype=bool)
    low = np.empty((n, T))
    for i in sorted(range(n), key=lambda k: -x0[k]):
        ahead = (x0 > x0[i]) & overlap[i]
        ahead[i] = False
        if crashed[i]:
            # a crashed vehicle does not drive (a = -v): it moves back only when a vehicle ahead
            # comes back into it (a reversing leader), pushed by one impact beyond touching
            if ahead.any():
                touch = 0.5 * (lengths[i] + lengths[ahead].max())
                c_lo[i, :, 0] = np.minimum(c_lo[i, :, 0], low[ahead].min(axis=0) - touch
                                           - A.impact_push_s * A.reverse_speed_max_mps)
        else:
            alt = low[ahead].min(axis=0) - A.chain_gap_max_m if ahead.any() else None
            if world.ego.x_m > x0[i]:
                alt = ego_low if alt is None else np.minimum(alt, ego_low)
            if alt is not None:
                c_lo[i, :, 0] = np.minimum(c_lo[i, :, 0], alt)
                has_ahead[i] = True
        low[i] = np.minimum.accumulate(c_lo[i, :, 0])
    speeds = np.array([o.speed_mps for o in world.others])
    v0_lo, v0_hi = (speeds - se)[:, None], (speeds + se)[:, None]
    v_lo[:] = np.maximum(v0_lo + A.accel_min_mps2 * t, np.minimum(A.speed_min_mps, np.maximum(v0_lo, 0.0)))
    # a vehicle with someone ahead in its band may run into or back away from it
    v_lo[has_ahead] = np.minimum(v_lo[has_ahead], -A.reverse_speed_max_mps)
    v_hi[:] = np.maximum(np.minimum(np.maximum(A.speed_max_mps, v0_hi), v0_hi + A.accel_max_mps2 * t), v_lo)
    v_lo[crashed] = np.minimum(v0_lo[crashed], 0.0)
    v_hi[crashed] = np.maximum(v0_hi[crashed], 0.0)
    # and from the back: a vehicle that runs into the one ahead pushes it (highway-env's impact)
    # at most to touching plus the impact push beyond its own highest x so far; the impact is
    # half the overlap predicted over one sub-step: at most half the pusher's speed times the
    # sub-step (impact_push_s), beyond touching
    v_push = np.maximum.accumulate(np.maximum(v_hi, 0.0), axis=1)
    high = np.empty((n, T))
    for i in sorted(range(n), key=lambda k: x0[k]):
        behind = (x0 < x0[i]) & overlap[i]
        behind[i] = False
        if behind.any():
            gap = 0.5 * (lengths[i] + lengths[behind].max())
            push = high[behind].max(axis=0) + gap + A.impact_push_s * v_push[behind].max(axis=0)
            c_hi[i, :, 0] = np.maximum(c_hi[i, :, 0], push)
        high[i] = np.maximum.accumulate(c_hi[i, :, 0])
    pad = np.array([other_vehicle_footprint_pad(bnds[i], o.heading_rad) for i, o in enumerate(world.others)])
    pad = pad.reshape(n, 1, 2)
    o_lo[:] = c_lo - pad
    o_hi[:] = c_hi + pad
    return OthersPrediction(times_s=t, centre_lo=c_lo, centre_hi=c_hi, occ_lo=o_lo, occ_hi=o_hi, speed_lo=v_lo,
                            speed_hi=v_hi, bands=tuple(bands), changing=tuple(changing),
                            bounds=tuple(bnds))


#: per Assumptions (by identity, the object kept alive with its entries): bounds_for's results
_BOUNDS_MEMO: dict[int, tuple[Assumptions, dict[tuple[object, ...], OtherVehicleBounds]]] = {}


def _bounds_memo(A: Assumptions) -> dict[tuple[object, ...], OtherVehicleBounds]:
    got = _BOUNDS_MEMO.get(id(A))
    if got is None or got[0] is not A:
        if len(_BOUNDS_MEMO) >= 8:
            _BOUNDS_MEMO.clear()
        got = _BOUNDS_MEMO[id(A)] = (A, {})
    elif len(got[1]) > 4096:
        got[1].clear()
    return got[1]


def _predict_others_compiled(world_set: WorldSet, road: Road | _HasRoad, assumptions: Assumptions,
                             times_s: np.ndarray, *, blind_lanes: frozenset[int] = frozenset(),
                             blind_mask: np.ndarray | None = None) -> OthersPrediction:
    """:func:`predict_others` with the chain, speeds, push and pads by the kernel
    ``predict_kernels.chain`` (the bands, the bounds and the kinematic bound as the reference's:
    ``Assumptions.bounds_for`` memoised, its results frozen values)."""
    road = _road(road)
    A = assumptions
    world = world_set.nominal
    others = world.others
    t = np.asarray(times_s, dtype=float).reshape(-1)
    n, T = len(others), t.shape[0]
    if n == 0:
        return _predict_others_reference(world_set, road, A, times_s, blind_lanes=blind_lanes, blind_mask=blind_mask)
    pe = max(world_set.position_error_m, A.position_error_m)
    se = max(world_set.speed_error_mps, A.speed_error_mps)
    memo = _bounds_memo(A)
    lw = road.lane_width_m
    # x, y, heading, speed, length, width of every vehicle (float64, as the reference's arrays)
    X = np.array([(o.x_m, o.y_m, o.heading_rad, o.speed_mps, o.length_m, o.width_m) for o in others],
                 dtype=np.float64).T
    crashed = [o.crashed for o in others]
    none: frozenset[int] = frozenset()
    got = [y_band(road, o, A, blind_lanes if (blind_mask is None or bool(blind_mask[i])) else none)
           for i, o in enumerate(others)]
    bands, changing = [g[0] for g in got], [g[1] for g in got]
    bnds: list[OtherVehicleBounds] = []
    cs = math.copysign
    for band, ch, o in zip(bands, changing, others, strict=True):
        key = (band, cs(1.0, band[0]), cs(1.0, band[1]), ch, o.length_m, o.width_m, o.crashed, lw)
        b = memo.get(key)
        if b is None:
            b = memo[key] = A.bounds_for(band, ch, o.length_m, o.width_m, crashed=o.crashed, lane_width_m=lw)
        bnds.append(b)
    H, HM = X[2], np.array([b.heading_max_rad for b in bnds], dtype=np.float64)
    cr = np.array(crashed, dtype=np.bool_)
    # min(max(h, -h_max), h_max) of Python (the first operand on a tie), a crashed one's h as it is
    h = np.where(-HM > H, -HM, H)
    h = np.where(cr, H, np.where(HM < h, HM, h))
    states = np.ascontiguousarray(np.stack((X[0], X[1], h, X[3]), axis=1))
    c_lo, c_hi = other_vehicles_reach_bounds(states, bnds, t, position_error_m=pe, speed_error_mps=se)
    BL = np.array(bands, dtype=np.float64).reshape(n, 2)
    V = np.stack((X[0], BL[:, 0], BL[:, 1], X[5], X[4], X[3], H, HM))
    Q = np.array((float(world_set.ego_set.lower[0]) - A.chain_gap_max_m, world.ego.x_m, A.chain_gap_max_m,
                  A.impact_push_s, A.reverse_speed_max_mps, A.accel_min_mps2, A.accel_max_mps2, A.speed_min_mps,
                  A.speed_max_mps, se), dtype=np.float64)
    # the reference's stable sorts by -x and by x
    front = np.argsort(-X[0], kind="stable").astype(np.int64)
    back = np.argsort(X[0], kind="stable").astype(np.int64)
    v_lo, v_hi = np.empty((n, T)), np.empty((n, T))
    o_lo, o_hi = np.empty((n, T, 2)), np.empty((n, T, 2))
    _pk.chain(front, back, V, cr, np.array(t, dtype=np.float64),
              c_lo, c_hi, Q, v_lo, v_hi, o_lo, o_hi, np.zeros(n, dtype=np.bool_))
    return OthersPrediction(times_s=t, centre_lo=c_lo, centre_hi=c_hi, occ_lo=o_lo, occ_hi=o_hi, speed_lo=v_lo,
                            speed_hi=v_hi, bands=tuple(bands), changing=tuple(changing), bounds=tuple(bnds))
