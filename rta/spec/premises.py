"""The runtime premise check: every other vehicle's observed state against what the declared
model (:class:`~rta.spec.assumptions.Assumptions`) predicted for it at the previous decision.

Every guarantee is conditional on the assumptions; this module makes a false premise visible
instead of silent. At each decision the monitor predicts every other vehicle one period ahead
(:func:`expect`, the same :func:`~rta.spec.prediction.predict_others` the spec uses, with the
declared lane-change freedom of a lane-keeping vehicle); at the next decision
:func:`check` compares the observed world with it and returns one
:class:`PremiseViolation` per vehicle and premise:

* ``"longitudinal"``: the centre's x outside the predicted range (acceleration, slip, chain,
  crash or reversal bounds);
* ``"speed"``: the speed outside its predicted range;
* ``"footprint"``: a corner of a vehicle still in its band outside its predicted occupancy: in
  x, and in y on each side except one toward a lane the vehicle may enter (a lane-keeping
  vehicle starting a change turns past its heading bound; its leading corners enter that lane,
  which the ``"band"`` premise allows; its trailing corners stay in the pad);
* ``"band"``: the centre's y outside every lane the vehicle may be in: its band, and for a
  lane-keeping vehicle the adjacent lanes too (MOBIL may start a change at any time), except a
  lane the ego occupied, which only ``"cut-in"`` allows;
* ``"cut-in"``: a lane-keeping vehicle entered a lane the ego occupied and was seen in (at the
  previous decision and now), directly ahead of the ego (no vehicle between). MOBIL's criterion refuses that while
  the ego moves (highway-env's ego has
  no desired speed, so IDM's free term for it is far below -2 m/s²); at a standstill the term is
  +3 m/s² and MOBIL lets a vehicle in from 7.75 m ahead (centres) — measured in Table I traffic,
  not in the model, reported here; ``amount`` is the distance ahead (m);
* at the start (:func:`check_start`): ``"reversing"`` (a speed below 0) and
  ``"crashed-inside"`` (a crashed vehicle overlapping another).

The check's records are in :mod:`rta.spec.premise_types`, :class:`Prior` in
:mod:`rta.spec.prior`, what it reads of a world in :mod:`rta.spec.premise_scene` and its
vectorised screen in :mod:`rta.spec.premise_screen`; every public name is importable from here.
"""

from __future__ import annotations

import dataclasses
import math
from typing import TYPE_CHECKING

import numpy as np

from rta.constants import SUBSTEPS_PER_PERIOD
from rta.spec.assumptions import Assumptions
from rta.spec.premise_scene import _expected_arrays, _interval_row, _may_enter, _Scene, _scene, _seen_lanes
from rta.spec.premise_screen import _screen
from rta.spec.premise_types import _TOL, Expectation, PremiseViolation, _memo
from rta.spec.prediction import PredictionContext
from rta.spec.prior import Prior
from rta.world import WorldSet, WorldState

if TYPE_CHECKING:
    from rta.spec.safety import SafetySpec

__all__ = ["PremiseViolation", "Expectation", "Prior", "expect", "check", "check_start", "prior"]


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
    others = world.others
    keep = [(i, k) for i, k in pairs
            if not (i in reported or (others[i].vehicle_id >= 0 and others[i].vehicle_id in excluded))]
    if len(keep) == n:
        # every vehicle kept (its rows in order): the earlier boxes as they are (copies)
        cols = np.fromiter((k for _, k in keep), dtype=np.intp, count=n)
        rows = np.arange(n)
        lo, hi = p.occ_lo[cols, j:], p.occ_hi[cols, j:]
        tail_lo, tail_hi = expected.tail_lo[cols, j:], expected.tail_hi[cols, j:]
    else:
        lo = np.full((n, T, 2), -np.inf)
        hi = np.full((n, T, 2), np.inf)
        tail_lo = np.full((n, T, 2), -np.inf)
        tail_hi = np.full((n, T, 2), np.inf)
    if keep:
        if len(keep) != n:
            rows = np.fromiter((i for i, _ in keep), dtype=np.intp, count=len(keep))
            cols = np.fromiter((k for _, k in keep), dtype=np.intp, count=len(keep))
            lo[rows], hi[rows] = p.occ_lo[cols, j:], p.occ_hi[cols, j:]
            tail_lo[rows], tail_hi[rows] = expected.tail_lo[cols, j:], expected.tail_hi[cols, j:]
        # x is bounded on both sides; y except toward a lane the vehicle may enter
        # (_may_enter of every kept vehicle at once: its band's reach past a side, then, for
        # a vehicle directly ahead of the ego in a lane the ego occupied, its own verdict)
        scene = _scene(world, spec)
        arr = _expected_arrays(expected)
        ahead = np.zeros(n, dtype=bool)
        for lane in expected.ego_lanes:
            ahead |= scene.ahead(lane)
        ahead_k = ahead[rows]
        for side, ext, b, fill in ((-1, arr["ext_lo"], lo, tail_lo), (+1, arr["ext_hi"], hi, tail_hi)):
            may = ext[cols]
            for r in np.flatnonzero(may & ahead_k).tolist():
                may[r] = _may_enter(world, keep[r][0], keep[r][1], spec, expected, side, j, scene)
            sel = rows[may]
            b[sel, :, 1] = fill[sel, :, 1] = -np.inf if side < 0 else np.inf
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
    # (far_lo, far_hi repeated along the times: the same minima and maxima, numpy's loops long)
    tail_lo = np.minimum(pred.occ_lo, np.repeat(far_lo, pred.occ_lo.shape[1], axis=1))
    tail_hi = np.maximum(pred.occ_hi, np.repeat(far_hi, pred.occ_hi.shape[1], axis=1))
    tail_hi[:, :, 0] = np.inf
    ws_prior = getattr(world_set, "prior", None)
    if ws_prior is not None and len(world.others):
        # nested in the certificate the decision rests on (Prior.clip), each claim in the
        # earlier one where it covers the time: an intersection of valid bounds (Prior.clip of
        # every vehicle at once: the same maxima and minima)
        k, ok, cols, run = ws_prior._lookup(pred.times_s)
        mo = min(len(world.others), ws_prior.lo.shape[0])
        m = min(len(world.others), ws_prior.tail_lo.shape[0])
        occ_lo, occ_hi = pred.occ_lo.copy(), pred.occ_hi.copy()
        if run is not None:
            r0, r1, c0 = run
            c1 = c0 + r1 - r0
            # (in place: the same maxima and minima, no temporaries)
            np.maximum(occ_lo[:mo, r0:r1], ws_prior.lo[:mo, c0:c1], out=occ_lo[:mo, r0:r1])
            np.minimum(occ_hi[:mo, r0:r1], ws_prior.hi[:mo, c0:c1], out=occ_hi[:mo, r0:r1])
            np.maximum(tail_lo[:m, r0:r1], ws_prior.tail_lo[:m, c0:c1], out=tail_lo[:m, r0:r1])
            np.minimum(tail_hi[:m, r0:r1], ws_prior.tail_hi[:m, c0:c1], out=tail_hi[:m, r0:r1])
        else:
            occ_lo[:mo, ok] = np.maximum(occ_lo[:mo, ok], ws_prior.lo[:mo, cols])
            occ_hi[:mo, ok] = np.minimum(occ_hi[:mo, ok], ws_prior.hi[:mo, cols])
            tail_lo[:m, ok] = np.maximum(tail_lo[:m, ok], ws_prior.tail_lo[:m, cols])
            tail_hi[:m, ok] = np.minimum(tail_hi[:m, ok], ws_prior.tail_hi[:m, cols])
        pred = dataclasses.replace(pred, occ_lo=occ_lo, occ_hi=occ_hi)
    # the lanes the ego occupies and is seen in by a deciding vehicle (its centre within half a
    # lane width plus the visibility margin: highway-env's neighbour_vehicles); into the others
    # (blind lanes) a lane-keeping vehicle may change (SafetySpec.blind_lanes)
    seen = spec.lane_width_m / 2 + A.lane_visibility_margin_m
    ego_lanes = _seen_lanes(world, spec, seen)
    tol = A.lane_tolerance_m + A.position_error_m
    allowed = []
    rows = []  # each vehicle's _interval_row (the check's arrays, made here once per band)
    beside: dict[tuple[float, float], tuple] = {}  # per band (vehicles share a few)
    alone: dict[tuple[float, float], tuple] = {}
    for i, o in enumerate(world.others):
        band = pred.bands[i]
        key = (band[0], band[1])
        if o.crashed:
            allowed.append((band,))
            row = alone.get(key)
            if row is None:
                row = alone[key] = _interval_row(band, (band,))
            rows.append(row)
            continue
        # MOBIL may start a change at any time (a changing vehicle, once in its target lane,
        # may decide again at once): it leaves its band toward a lane next to one of its
        # band's lanes (into a lane the ego occupies only under MOBIL's criterion: "cut-in")
        got = beside.get(key)
        if got is None:
            extra = []
            own = spec.lanes_covered(band[0], band[1])
            for ln in sorted({m for k in own for m in (k - 1, k + 1)} - own):
                if 0 <= ln < spec.lanes:
                    extra.append((min(band[0], spec.lane_center(ln) - tol), max(band[1], spec.lane_center(ln) + tol)))
            got = beside[key] = (extra, _interval_row(band, (band, *extra)))
        allowed.append((band, *got[0]))
        rows.append(got[1])
    out = Expectation(pred, tuple(allowed), ego_lanes, len(world.others), seen,
                      tuple(o.vehicle_id for o in world.others), float(world.time_s), float(period_s),
                      tail_lo, tail_hi)
    _expected_arrays(out, rows)
    return out


def _match(expected: Expectation, world: WorldState) -> tuple[list[tuple[int, int]], list[PremiseViolation]]:
    """Pairs ``(index now, index in the expectation)`` of the same vehicles — by identity when
    both worlds carry unique identities, else by index when the counts agree — and the
    violations for vehicles that appeared or vanished (or a count that changed unmatched).
    Memoised for the last world matched (new lists each call)."""
    memo = _memo(expected)
    got = memo.get("match")
    if got is None or got[0] is not world:
        got = memo["match"] = (world, *_match_new(expected, world))
    return list(got[1]), list(got[2])


def _match_new(expected: Expectation, world: WorldState) -> tuple[list[tuple[int, int]], list[PremiseViolation]]:
    now = [o.vehicle_id for o in world.others]
    where = _expected_arrays(expected)["where"]
    if where is not None and all(v >= 0 for v in now) and len(set(now)) == len(now):
        pairs = [(i, where[v]) for i, v in enumerate(now) if v in where]
        out = [PremiseViolation(i, "appeared", 0.0, f"vehicle {v} was not on the road at the previous decision: "
                                                   "no prediction covers it")
               for i, v in enumerate(now) if v not in where]
        if len(pairs) != len(where):
            gone = sorted(set(expected.ids) - set(now))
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
    if not pairs:
        return tuple(out)
    scene = _scene(world, spec)
    for (i, k), flagged in zip(pairs, _screen(expected, world, spec, pairs, j), strict=True):
        if flagged:
            _check_vehicle(expected, world, spec, i, k, j, scene, out)
    return tuple(out)




def _check_vehicle(expected: Expectation, world: WorldState, spec: SafetySpec, i: int, k: int, j: int,
                   scene: _Scene, out: list[PremiseViolation]) -> None:
    """The premises of vehicle ``i`` (``k`` in the expectation) at column ``j``: its violations
    appended to ``out``, in the check's order."""
    p = expected.prediction
    ego = world.ego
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
    corners = o.corners()
    cx, cy = corners[:, 0], corners[:, 1]
    olo, ohi = p.occ_lo[k, j], p.occ_hi[k, j]
    sides = [olo[0] - cx.min(), cx.max() - ohi[0]]
    if not _may_enter(world, i, k, spec, expected, -1, j, scene):
        sides.append(olo[1] - cy.min())
    if not _may_enter(world, i, k, spec, expected, +1, j, scene):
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
        return
    band = p.bands[k]
    # a vehicle that started a change toward a lane the ego occupied and was seen in (at the
    # previous decision and now), directly ahead of the ego: MOBIL's criterion refuses it
    # while the ego moves; reported from the first observation on which its footprint
    # crosses into that lane (its centre may still be in its own lane)
    for lane in sorted(expected.ego_lanes & scene.seen(expected.seen_m)):
        lc = spec.lane_center(lane)
        if band[0] - _TOL <= lc <= band[1] + _TOL and olo[1] - _TOL <= lc <= ohi[1] + _TOL:
            continue  # a lane of its band (and of its occupancy, nested or not): no entry
        w2 = spec.lane_width_m / 2
        enters = cy.max() > lc - w2 + _TOL and cy.min() < lc + w2 - _TOL  # its footprint is in the lane
        if enters and scene.directly_ahead(i, lane):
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
