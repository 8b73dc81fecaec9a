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
    """What the model predicts for every other vehicle one period after a decision."""

    prediction: OthersPrediction
    y_allowed: tuple[tuple[tuple[float, float], ...], ...]
    ego_lanes: frozenset[int]
    n_others: int
    seen_m: float = 3.0  # a deciding vehicle sees the ego in a lane within this of its centre


def expect(world_set: WorldSet, spec: SafetySpec, assumptions: Assumptions, period_s: float, *, substeps: int = 5,
           cache: dict[Any, Any] | None = None) -> Expectation:
    """The declared model's prediction of every other vehicle at ``period_s`` after now
    (``cache``: the decision's prediction cache of :meth:`SafetySpec.check`, reused)."""
    A = assumptions
    world = world_set.nominal
    times = np.linspace(0.0, period_s, substeps + 1)
    full = spec.predict(world_set, A, times, frozenset(), np.ones(len(world.others), dtype=bool), cache)
    pred = dataclasses.replace(full, times_s=full.times_s[-1:], centre_lo=full.centre_lo[:, -1:],
                               centre_hi=full.centre_hi[:, -1:], occ_lo=full.occ_lo[:, -1:], occ_hi=full.occ_hi[:, -1:],
                               speed_lo=full.speed_lo[:, -1:], speed_hi=full.speed_hi[:, -1:])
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
    return Expectation(pred, tuple(allowed), ego_lanes, len(world.others), seen)


def check(expected: Expectation | None, world: WorldState, spec: SafetySpec) -> tuple[PremiseViolation, ...]:
    """Compare the observed ``world`` with the ``expected`` prediction (``None``: nothing to
    compare). Vehicles are matched by index (highway-env keeps its road's vehicle order)."""
    if expected is None or len(world.others) != expected.n_others:
        return ()
    p = expected.prediction
    out: list[PremiseViolation] = []
    ego = world.ego
    for i, o in enumerate(world.others):
        lo, hi = p.centre_lo[i, 0], p.centre_hi[i, 0]
        if o.x_m < lo[0] - _TOL or o.x_m > hi[0] + _TOL:
            by = lo[0] - o.x_m if o.x_m < lo[0] else o.x_m - hi[0]
            out.append(
                PremiseViolation(
                    i,
                    "longitudinal",
                    by,
                    f"x {o.x_m:.2f} m outside [{lo[0]:.2f}, {hi[0]:.2f}] m (speed {o.speed_mps:.2f} m/s)",
                )
            )
        vl, vh = p.speed_lo[i, 0], p.speed_hi[i, 0]
        if o.speed_mps < vl - _TOL or o.speed_mps > vh + _TOL:
            by = vl - o.speed_mps if o.speed_mps < vl else o.speed_mps - vh
            out.append(
                PremiseViolation(i, "speed", by, f"speed {o.speed_mps:.2f} m/s outside [{vl:.2f}, {vh:.2f}] m/s")
            )
        # the footprint inside the predicted occupancy. A lane-keeping vehicle that starts a
        # change turns past the heading bound: the corners on the side it turns toward (or comes
        # back from) enter the adjacent lane, which the band premise allows when that lane is not
        # the ego's (y_allowed); the other side is bounded (the rear axle moves along the heading,
        # so the trailing corners never swing out beyond the pad at the heading bound)
        ivals = expected.y_allowed[i]
        in_band_now = p.bands[i][0] - _TOL <= o.y_m <= p.bands[i][1] + _TOL
        if in_band_now:
            cx, cy = o.corners()[:, 0], o.corners()[:, 1]
            olo, ohi = p.occ_lo[i, 0], p.occ_hi[i, 0]
            may_leave_lo = _may_enter(world, i, spec, expected, -1)
            may_leave_hi = _may_enter(world, i, spec, expected, +1)
            sides = [olo[0] - cx.min(), cx.max() - ohi[0]]
            if not may_leave_lo:
                sides.append(olo[1] - cy.min())
            if not may_leave_hi:
                sides.append(cy.max() - ohi[1])
            over = max(sides)
            if over > _TOL and not (o.x_m < lo[0] - _TOL or o.x_m > hi[0] + _TOL):
                out.append(
                    PremiseViolation(
                        i,
                        "footprint",
                        over,
                        f"a corner {over:.2f} m outside the predicted occupancy (heading {o.heading_rad:.3f} rad)",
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
        band = p.bands[i]
        if band[0] - _TOL <= o.y_m <= band[1] + _TOL:
            continue
        # a lane-keeping vehicle that started a change: into a lane the ego occupied, ahead of
        # the ego, only under MOBIL's criterion
        lane = spec.lane_of(o.y_m)
        was_in = band[0] <= spec.lane_center(lane) <= band[1]  # still in a lane of its band: no entry
        # into a lane the ego was seen in at the previous decision and is still seen in now (a
        # vehicle that decided while the ego was out of sight of that lane — changing away from
        # it — is the blind-lane rule's, which the spec covers)
        if not was_in and lane in expected.ego_lanes and lane in _seen_lanes(world, spec, expected.seen_m):
            if _directly_ahead(world, i, spec, lane):
                out.append(
                    PremiseViolation(
                        i,
                        "cut-in",
                        o.x_m - ego.x_m,
                        f"entered the ego's lane {lane} directly ahead of it ({o.x_m - ego.x_m:.1f} m, "
                        f"ego at {ego.speed_mps:.2f} m/s): not in the model",
                    )
                )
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


def _may_enter(world: WorldState, i: int, spec: SafetySpec, expected: Expectation, side: int) -> bool:
    """Whether the declared model lets vehicle ``i`` start a change toward ``side`` (-1: lower y,
    +1: higher y) beyond its band: an allowed interval reaches past the band there, and the lane
    there is not one the ego occupies with ``i`` directly ahead of it (``"cut-in"``)."""
    band = expected.prediction.bands[i]
    edge = band[0] if side < 0 else band[1]
    if not any((a < edge - _TOL) if side < 0 else (b > edge + _TOL) for a, b in expected.y_allowed[i][1:]):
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
