"""The premise check as it was before it was vectorised (``rta/spec/premises.py`` at
6ac56af), kept verbatim as the reference that ``test_premises_fast.py`` compares the fast
check with: the same verdicts and the same floats. ``Prior``'s methods are functions here
(``_index(prior, ...)``, ``clip(prior, ...)``, ``tail(prior, ...)``)."""

from __future__ import annotations

import dataclasses
import math
from typing import TYPE_CHECKING

import numpy as np

from rta.constants import SUBSTEPS_PER_PERIOD
from rta.spec.assumptions import Assumptions
from rta.spec.premises import Expectation, PremiseViolation, Prior
from rta.spec.prediction import PredictionContext
from rta.world import WorldSet, WorldState

if TYPE_CHECKING:
    from rta.spec.safety import SafetySpec

_TOL = 1e-6


def _index(self: Prior, times_s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    k = np.rint(np.asarray(times_s, dtype=float) / self.dt_s).astype(int)
    ok = (np.abs(k * self.dt_s - times_s) <= 1e-6) & (k >= 0) & (k < self.lo.shape[1])
    return np.where(ok, k, 0), ok

def clip(self: Prior, i: int, times_s: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Vehicle ``i``'s occupancy boxes ``lo``/``hi`` (shape (T, 2) at ``times_s`` after this
    decision) intersected with the earlier prediction where it covers those times (new
    arrays; an empty intersection is kept as it comes: the model then excludes the vehicle
    there)."""
    if i >= self.lo.shape[0]:
        return lo, hi
    k, ok = _index(self, times_s)
    lo = lo.copy()
    hi = hi.copy()
    lo[ok] = np.maximum(lo[ok], self.lo[i, k[ok]])
    hi[ok] = np.minimum(hi[ok], self.hi[i, k[ok]])
    return lo, hi

def tail(self: Prior, i: int, t_stop_s: float) -> tuple[np.ndarray, np.ndarray] | None:
    """The earlier certificate's standing-tail region of vehicle ``i`` for every time after
    ``t_stop_s`` (after this decision), as ``(lo, hi)`` over (x, y); ``None`` where it does
    not cover the time."""
    if i >= self.lo.shape[0]:
        return None
    k, ok = _index(self, np.array([t_stop_s]))
    if not ok[0]:
        return None
    return self.tail_lo[i, int(k[0])], self.tail_hi[i, int(k[0])]




def prior(expected: Expectation | None, world: WorldState, spec: SafetySpec,
          excluded: frozenset[int] | set[int] = frozenset(),
          violations: tuple[PremiseViolation, ...] | None = None) -> Prior | None:
    """The :class:`Prior` of ``expected`` (the prediction of the certificate in force) for the
    observed ``world``, or ``None`` when it cannot serve (no expectation, no free prediction, an
    observation at a time it does not cover). A vehicle the check reports now, or one whose
    identity is in ``excluded`` (reported at an earlier observation since the expectation), or
    one not matched, gets no bound (``violations``: the check's result for ``world``, if at hand)."""
    if expected is None or expected.tail_lo is None or expected.tail_hi is None:
        return None
    j = _column(expected, world, None)
    if j is None:
        return None
    pairs, _ = _match(expected, world)
    reported = {v.vehicle for v in (check(expected, world, spec) if violations is None else violations)}
    p = expected.prediction
    n, T = len(world.others), p.times_s.shape[0] - j
    lo = np.full((n, T, 2), -np.inf)
    hi = np.full((n, T, 2), np.inf)
    tail_lo = np.full((n, T, 2), -np.inf)
    tail_hi = np.full((n, T, 2), np.inf)
    for i, k in pairs:
        o = world.others[i]
        if i in reported or (o.vehicle_id >= 0 and o.vehicle_id in excluded):
            continue
        lo[i], hi[i] = p.occ_lo[k, j:], p.occ_hi[k, j:]
        tail_lo[i], tail_hi[i] = expected.tail_lo[k, j:], expected.tail_hi[k, j:]
        # x is bounded on both sides; y except toward a lane the vehicle may enter
        if _may_enter(world, i, k, spec, expected, -1, j):
            lo[i, :, 1] = tail_lo[i, :, 1] = -np.inf
        if _may_enter(world, i, k, spec, expected, +1, j):
            hi[i, :, 1] = tail_hi[i, :, 1] = np.inf
    dt = float(p.times_s[1] - p.times_s[0]) if p.times_s.shape[0] > 1 else expected.period_s
    return Prior(float(p.times_s[j]), dt, lo, hi, tail_lo, tail_hi)


def expect(world_set: WorldSet, spec: SafetySpec, assumptions: Assumptions, period_s: float, *,
           substeps: int = SUBSTEPS_PER_PERIOD,
           context: PredictionContext | None = None, horizon_s: float | None = None) -> Expectation:
    """The declared model's prediction of every other vehicle at the sub-steps
    ``period_s / substeps`` apart from now up to ``horizon_s`` (default: one period) —
    what a certificate made now rests on, so that :func:`check` can compare every later
    observation with it (``context``: the decision's
    :class:`~rta.spec.prediction.PredictionContext`, reused)."""
    A = assumptions
    world = world_set.nominal
    dt = period_s / substeps
    n = max(int(round((period_s if horizon_s is None else max(horizon_s, period_s)) / dt)), substeps)
    # the grid (a prefix of the decision's shared prediction) and the standing tail's far time
    # (read from the same prediction where the decision has one)
    front = np.ones(len(world.others), dtype=bool)
    pred = spec.predict(world_set, A, dt * np.arange(n + 1), frozenset(), front, context)
    far_lo, far_hi = spec.far_prediction(pred, world_set, A, frozenset(), front, context)
    far_lo, far_hi = far_lo[:, None, :], far_hi[:, None, :]
    # the standing-tail region for a stop at each time (SafetySpec.check's claim: x above the
    # lower of its lower bounds then and at the far time, y in the hull of the ranges then)
    tail_lo = np.minimum(pred.occ_lo, far_lo)
    tail_hi = np.maximum(pred.occ_hi, far_hi)
    tail_hi[:, :, 0] = np.inf
    ws_prior = getattr(world_set, "prior", None)
    if ws_prior is not None and len(world.others):
        # nested in the certificate the decision rests on (Prior.clip), each claim in the
        # earlier one where it covers the time: an intersection of valid bounds
        clipped = [clip(ws_prior, i, pred.times_s, pred.occ_lo[i], pred.occ_hi[i]) for i in range(len(world.others))]
        pred = dataclasses.replace(pred, occ_lo=np.stack([c[0] for c in clipped]),
                                   occ_hi=np.stack([c[1] for c in clipped]))
        k, ok = _index(ws_prior, pred.times_s)
        m = min(len(world.others), ws_prior.tail_lo.shape[0])
        tail_lo[:m, ok] = np.maximum(tail_lo[:m, ok], ws_prior.tail_lo[:m, k[ok]])
        tail_hi[:m, ok] = np.minimum(tail_hi[:m, ok], ws_prior.tail_hi[:m, k[ok]])
    # the lanes the ego occupies and is seen in by a deciding vehicle (its centre within half a
    # lane width plus the visibility margin: highway-env's neighbour_vehicles); into the others
    # (blind lanes) a lane-keeping vehicle may change (SafetySpec.blind_lanes)
    seen = spec.lane_width_m / 2 + A.lane_visibility_margin_m
    ego_lanes = _seen_lanes(world, spec, seen)
    tol = A.lane_tolerance_m + A.position_error_m
    allowed = []
    for i, o in enumerate(world.others):
        ivals = [pred.bands[i]]
        if not o.crashed:
            # MOBIL may start a change at any time (a changing vehicle, once in its target lane,
            # may decide again at once): it leaves its band toward a lane next to one of its
            # band's lanes (into a lane the ego occupies only under MOBIL's criterion: "cut-in")
            own = spec.lanes_covered(pred.bands[i][0], pred.bands[i][1])
            for ln in sorted({m for k in own for m in (k - 1, k + 1)} - own):
                if 0 <= ln < spec.lanes:
                    ivals.append((min(pred.bands[i][0], spec.lane_center(ln) - tol),
                                  max(pred.bands[i][1], spec.lane_center(ln) + tol)))
        allowed.append(tuple(ivals))
    return Expectation(pred, tuple(allowed), ego_lanes, len(world.others), seen,
                       tuple(o.vehicle_id for o in world.others), float(world.time_s), float(period_s),
                       tail_lo, tail_hi)


def _match(expected: Expectation, world: WorldState) -> tuple[list[tuple[int, int]], list[PremiseViolation]]:
    """Pairs ``(index now, index in the expectation)`` of the same vehicles — by identity when
    both worlds carry unique identities, else by index when the counts agree — and the
    violations for vehicles that appeared or vanished (or a count that changed unmatched)."""
    now = [o.vehicle_id for o in world.others]
    then = list(expected.ids)
    ided = (len(then) == expected.n_others and all(v >= 0 for v in now + then)
            and len(set(now)) == len(now) and len(set(then)) == len(then))
    if ided:
        where = {v: j for j, v in enumerate(then)}
        pairs = [(i, where[v]) for i, v in enumerate(now) if v in where]
        out = [PremiseViolation(i, "appeared", 0.0, f"vehicle {v} was not on the road at the previous decision: "
                                                   "no prediction covers it")
               for i, v in enumerate(now) if v not in where]
        gone = sorted(set(then) - set(now))
        out += [PremiseViolation(-1, "vanished", 0.0, f"vehicle {v} left the road since the previous decision")
                for v in gone]
        return pairs, out
    if len(world.others) != expected.n_others:
        return [], [PremiseViolation(-1, "count", float(len(world.others) - expected.n_others),
                                     f"{len(world.others)} other vehicles, {expected.n_others} predicted; without "
                                     "identities no vehicle can be matched: nothing of this world is checked")]
    return [(i, i) for i in range(len(world.others))], []


def _column(expected: Expectation, world: WorldState, elapsed_s: float | None) -> int | None:
    """The index of the prediction's time equal to the time elapsed since the expectation
    (``world.time_s - expected.time_s``; a world without a clock, at the same time, reads as
    one period later, the premise check's original reading); ``None`` when it is not one."""
    t = expected.prediction.times_s
    e = world.time_s - expected.time_s if elapsed_s is None else float(elapsed_s)
    if elapsed_s is None and abs(e) <= 1e-9:
        e = expected.period_s
    j = int(np.argmin(np.abs(t - e)))
    return j if abs(float(t[j]) - e) <= 1e-6 and j > 0 else None


def check(expected: Expectation | None, world: WorldState, spec: SafetySpec, *,
          elapsed_s: float | None = None) -> tuple[PremiseViolation, ...]:
    """Compare the observed ``world`` with the ``expected`` prediction at the time elapsed
    since it was made (``None``: nothing to compare). Vehicles are matched by identity
    (:func:`_match`): a vehicle that appeared or vanished, or a changed count without
    identities, is a reported event; an observation at a time the expectation does not
    predict (past its horizon, or off its sub-steps) is one too (``"untracked"``)."""
    if expected is None:
        return ()
    pairs, out = _match(expected, world)
    j = _column(expected, world, elapsed_s)
    if j is None:
        e = world.time_s - expected.time_s if elapsed_s is None else float(elapsed_s)
        return (*out, PremiseViolation(-1, "untracked", float(e),
                                       f"observed {e:.2f} s after the prediction, which covers "
                                       f"{float(expected.prediction.times_s[-1]):.2f} s: nothing is checked"))
    p = expected.prediction
    ego = world.ego
    for i, k in pairs:
        o = world.others[i]
        lo, hi = p.centre_lo[k, j], p.centre_hi[k, j]
        x_out = o.x_m < lo[0] - _TOL or o.x_m > hi[0] + _TOL
        if x_out:
            by = lo[0] - o.x_m if o.x_m < lo[0] else o.x_m - hi[0]
            out.append(
                PremiseViolation(
                    i,
                    "longitudinal",
                    by,
                    f"x {o.x_m:.2f} m outside [{lo[0]:.2f}, {hi[0]:.2f}] m (speed {o.speed_mps:.2f} m/s)",
                )
            )
        vl, vh = p.speed_lo[k, j], p.speed_hi[k, j]
        if o.speed_mps < vl - _TOL or o.speed_mps > vh + _TOL:
            by = vl - o.speed_mps if o.speed_mps < vl else o.speed_mps - vh
            out.append(
                PremiseViolation(i, "speed", by, f"speed {o.speed_mps:.2f} m/s outside [{vl:.2f}, {vh:.2f}] m/s")
            )
        # the footprint inside the predicted occupancy, in every class and wherever the centre
        # is. A lane-keeping vehicle that starts a change turns past the heading bound: the
        # corners on the side it turns toward (or comes back from) enter the adjacent lane,
        # which the band premise allows when that lane is not one the ego occupies with the
        # vehicle directly ahead of it (y_allowed, _may_enter); every other side is bounded (the
        # rear axle moves along the heading, so the trailing corners never swing out beyond the
        # pad at the heading bound; a reversing vehicle's front does, and is reported)
        ivals = expected.y_allowed[k]
        cx, cy = o.corners()[:, 0], o.corners()[:, 1]
        olo, ohi = p.occ_lo[k, j], p.occ_hi[k, j]
        sides = [olo[0] - cx.min(), cx.max() - ohi[0]]
        if not _may_enter(world, i, k, spec, expected, -1, j):
            sides.append(olo[1] - cy.min())
        if not _may_enter(world, i, k, spec, expected, +1, j):
            sides.append(cy.max() - ohi[1])
        over = max(sides)
        if over > _TOL and not x_out:
            out.append(
                PremiseViolation(
                    i,
                    "footprint",
                    over,
                    f"a corner {over:.2f} m outside the predicted occupancy (heading {o.heading_rad:.3f} rad, "
                    f"speed {o.speed_mps:.2f} m/s)",
                )
            )
        # the band premise allows one change (MOBIL's) within a period: checked against one
        # period's prediction only; past it a vehicle that left through a side it may leave may
        # have decided again (an older certificate's check keeps the footprint and the cut-in
        # premises, and the monitor checks the last decision's prediction beside it)
        if float(p.times_s[j]) <= expected.period_s + 1e-6 and not any(a - _TOL <= o.y_m <= b + _TOL for a, b in ivals):
            by = min(min(abs(o.y_m - a), abs(o.y_m - b)) for a, b in ivals)
            out.append(
                PremiseViolation(
                    i, "band", by, f"y {o.y_m:.2f} m outside {[(round(a, 2), round(b, 2)) for a, b in ivals]}"
                )
            )
            continue
        band = p.bands[k]
        # a vehicle that started a change toward a lane the ego occupied and was seen in (at the
        # previous decision and now), directly ahead of the ego: MOBIL's criterion refuses it
        # while the ego moves; reported from the first observation on which its footprint
        # crosses into that lane (its centre may still be in its own lane)
        for lane in sorted(expected.ego_lanes & _seen_lanes(world, spec, expected.seen_m)):
            lc = spec.lane_center(lane)
            if band[0] - _TOL <= lc <= band[1] + _TOL and olo[1] - _TOL <= lc <= ohi[1] + _TOL:
                continue  # a lane of its band (and of its occupancy, nested or not): no entry
            w2 = spec.lane_width_m / 2
            enters = cy.max() > lc - w2 + _TOL and cy.min() < lc + w2 - _TOL  # its footprint is in the lane
            if enters and _directly_ahead(world, i, spec, lane):
                out.append(
                    PremiseViolation(
                        i,
                        "cut-in",
                        o.x_m - ego.x_m,
                        f"entering the ego's lane {lane} directly ahead of it ({o.x_m - ego.x_m:.1f} m, "
                        f"ego at {ego.speed_mps:.2f} m/s): not in the model",
                    )
                )
                break
    return tuple(out)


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
    o, ego = world.others[i], world.ego
    if o.x_m + o.length_m / 2 <= ego.x_m - ego.length_m / 2:
        return False
    return not any(j != i and spec.lane_of(q.y_m) == lane and ego.x_m < q.x_m < o.x_m
                   for j, q in enumerate(world.others))


def _may_enter(world: WorldState, i: int, k: int, spec: SafetySpec, expected: Expectation, side: int,
               j: int | None = None) -> bool:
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
    lanes = {spec.lane_of(edge + side * spec.lane_width_m / 2)}
    if j is not None:
        lanes.add(spec.lane_of(float(p.occ_lo[k, j, 1] if side < 0 else p.occ_hi[k, j, 1])))
    return not any(lane in expected.ego_lanes and _directly_ahead(world, i, spec, lane) for lane in lanes)


def check_start(world: WorldState) -> tuple[PremiseViolation, ...]:
    """Premises a world violates at the start: a vehicle moving backwards, a crashed vehicle
    overlapping another (the model cannot say where an overlap resolves to)."""
    out: list[PremiseViolation] = []
    for i, o in enumerate(world.others):
        if o.speed_mps < 0.0:
            out.append(PremiseViolation(i, "reversing", -o.speed_mps, f"speed {o.speed_mps:.2f} m/s < 0 at the start"))
        if o.crashed:
            for j, q in enumerate(world.others):
                if j != i and math.hypot(o.x_m - q.x_m, o.y_m - q.y_m) < o.length_m + q.length_m and o.gap_m(q) <= 0.0:
                    out.append(PremiseViolation(i, "crashed-inside", 0.0, f"crashed vehicle {i} overlaps vehicle {j}"))
                    break
    return tuple(out)
