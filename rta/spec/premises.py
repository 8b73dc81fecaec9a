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
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from rta.spec.assumptions import Assumptions
from rta.spec.prediction import OthersPrediction
from rta.world import WorldSet, WorldState

if TYPE_CHECKING:
    from rta.spec.safety import SafetySpec

__all__ = ["PremiseViolation", "Expectation", "expect", "check", "check_start"]

_TOL = 1e-6


@dataclass(frozen=True)
class PremiseViolation:
    """One observed violation of a premise.

    Attributes:
        vehicle: index into ``world.others``.
        premise: ``"longitudinal"``, ``"speed"``, ``"footprint"``, ``"band"``, ``"cut-in"``, ``"reversing"`` or
            ``"crashed-inside"``.
        amount: by how much (m, m/s or m/s², see ``detail``).
        detail: what was predicted and what came.
    """

    vehicle: int
    premise: str
    amount: float
    detail: str

    def to_dict(self) -> dict[str, Any]:
        return {"vehicle": self.vehicle, "premise": self.premise, "amount": round(float(self.amount), 4),
                "detail": self.detail}


@dataclass(frozen=True)
class Expectation:
    """What the model predicts for every other vehicle after a decision, at the times of
    ``prediction.times_s`` (relative to the decision, made at world time ``time_s``).

    ``ids``: each vehicle's identity (:attr:`~rta.world.VehicleState.vehicle_id`, ``-1`` when
    the world carries none); the check matches vehicles by it.
    """

    prediction: OthersPrediction
    y_allowed: tuple[tuple[tuple[float, float], ...], ...]
    ego_lanes: frozenset[int]
    n_others: int
    seen_m: float = 3.0  # a deciding vehicle sees the ego in a lane within this of its centre
    ids: tuple[int, ...] = ()
    time_s: float = 0.0
    period_s: float = 0.5


def expect(world_set: WorldSet, spec: SafetySpec, assumptions: Assumptions, period_s: float, *, substeps: int = 5,
           cache: dict[Any, Any] | None = None, horizon_s: float | None = None) -> Expectation:
    """The declared model's prediction of every other vehicle at the sub-steps
    ``period_s / substeps`` apart from now up to ``horizon_s`` (default: one period) —
    what a certificate made now rests on, so that :func:`check` can compare every later
    observation with it (``cache``: the decision's prediction cache of
    :meth:`SafetySpec.check`, reused)."""
    A = assumptions
    world = world_set.nominal
    dt = period_s / substeps
    n = max(int(round((period_s if horizon_s is None else max(horizon_s, period_s)) / dt)), substeps)
    times = dt * np.arange(n + 1)
    pred = spec.predict(world_set, A, times, frozenset(), np.ones(len(world.others), dtype=bool), cache)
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
                       tuple(o.vehicle_id for o in world.others), float(world.time_s), float(period_s))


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
        if not _may_enter(world, i, k, spec, expected, -1):
            sides.append(olo[1] - cy.min())
        if not _may_enter(world, i, k, spec, expected, +1):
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
        if not any(a - _TOL <= o.y_m <= b + _TOL for a, b in ivals):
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
            if band[0] - _TOL <= lc <= band[1] + _TOL:
                continue  # a lane of its band: no entry
            w2 = spec.lane_width_m / 2
            enters = cy.max() > lc - w2 + _TOL if lc > band[1] else cy.min() < lc + w2 - _TOL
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


def _may_enter(world: WorldState, i: int, k: int, spec: SafetySpec, expected: Expectation, side: int) -> bool:
    """Whether the declared model lets vehicle ``i`` (``k`` in the expectation) start a change
    toward ``side`` (-1: lower y, +1: higher y) beyond its band: an allowed interval reaches past
    the band there, and the lane there is not one the ego occupies with ``i`` directly ahead of
    it (``"cut-in"``). So the side toward the ego's lane is always checked for a vehicle ahead
    of the ego: a vehicle that reverses in the middle of a change swings its front to the side
    away from the lane it steers to (``steering_control``'s heading command changes sign with
    the speed), outside the model, and is reported."""
    band = expected.prediction.bands[k]
    edge = band[0] if side < 0 else band[1]
    if not any((a < edge - _TOL) if side < 0 else (b > edge + _TOL) for a, b in expected.y_allowed[k][1:]):
        return False
    lane = spec.lane_of(edge + side * spec.lane_width_m / 2)
    return not (lane in expected.ego_lanes and _directly_ahead(world, i, spec, lane))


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
