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
* ``"band"``: the centre's y outside every lane the vehicle may be in: its band, and for a
  lane-keeping vehicle the adjacent lanes too (MOBIL may start a change at any time), except a
  lane the ego occupied, which only ``"cut-in"`` allows;
* ``"cut-in"``: a lane-keeping vehicle entered a lane the ego occupied, ahead of the ego, where
  MOBIL's criterion (the ego, as its new follower, need not brake harder than 2 m/s² by IDM)
  does not hold;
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
# highway-env's IDM and MOBIL constants (IDMVehicle), for the cut-in premise
_IDM_ACC = 3.0
_IDM_B = 5.0
_IDM_D0 = 10.0
_IDM_T = 1.5
_MOBIL_MAX_BRAKING = 2.0


@dataclass(frozen=True)
class PremiseViolation:
    """One observed violation of a premise.

    Attributes:
        vehicle: index into ``world.others``.
        premise: ``"longitudinal"``, ``"speed"``, ``"band"``, ``"cut-in"``, ``"reversing"`` or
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


def expect(world_set: WorldSet, spec: SafetySpec, assumptions: Assumptions, period_s: float, *, substeps: int = 5,
           cache: dict[Any, Any] | None = None) -> Expectation:
    """The declared model's prediction of every other vehicle at ``period_s`` after now
    (``cache``: the decision's prediction cache of :meth:`SafetySpec.check`, reused)."""
    A = assumptions
    world = world_set.nominal
    ego = world.ego
    times = np.linspace(0.0, period_s, substeps + 1)
    full = spec._predict(world_set, A, times, frozenset(), np.ones(len(world.others), dtype=bool), cache)
    pred = dataclasses.replace(full, times_s=full.times_s[-1:], centre_lo=full.centre_lo[:, -1:],
                               centre_hi=full.centre_hi[:, -1:], occ_lo=full.occ_lo[:, -1:], occ_hi=full.occ_hi[:, -1:],
                               speed_lo=full.speed_lo[:, -1:], speed_hi=full.speed_hi[:, -1:])
    ego_lanes = frozenset(spec.lanes_covered(ego.y_m - ego.width_m / 2, ego.y_m + ego.width_m / 2))
    tol = A.lane_tolerance_m + A.position_error_m
    allowed = []
    for i, o in enumerate(world.others):
        ivals = [pred.bands[i]]
        if not pred.changing[i] and not o.crashed:
            lane = spec.lane_of(o.y_m)
            for ln in (lane - 1, lane + 1):
                if 0 <= ln < spec.lanes:
                    # MOBIL may start a change at any time: it leaves its band toward that lane
                    # (into a lane the ego occupies only under MOBIL's criterion: "cut-in")
                    ivals.append((min(pred.bands[i][0], spec.lane_center(ln) - tol),
                                  max(pred.bands[i][1], spec.lane_center(ln) + tol)))
        allowed.append(tuple(ivals))
    return Expectation(pred, tuple(allowed), ego_lanes, len(world.others))


def _idm_braking_on_follower(v_f: float, v_l: float, d_m: float) -> float:
    """IDM's acceleration of a follower at speed ``v_f`` (its desired speed, so only the
    interaction term counts) behind a leader at ``v_l``, centres ``d_m`` apart."""
    d_star = _IDM_D0 + v_f * _IDM_T + v_f * (v_f - v_l) / (2 * math.sqrt(_IDM_ACC * _IDM_B))
    return -_IDM_ACC * (d_star / max(d_m, 1e-6)) ** 2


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
            out.append(PremiseViolation(i, "longitudinal", by,
                                        f"x {o.x_m:.2f} m outside [{lo[0]:.2f}, {hi[0]:.2f}] m (speed {o.speed_mps:.2f} m/s)"))
        vl, vh = p.speed_lo[i, 0], p.speed_hi[i, 0]
        if o.speed_mps < vl - _TOL or o.speed_mps > vh + _TOL:
            by = vl - o.speed_mps if o.speed_mps < vl else o.speed_mps - vh
            out.append(PremiseViolation(i, "speed", by, f"speed {o.speed_mps:.2f} m/s outside [{vl:.2f}, {vh:.2f}] m/s"))
        ivals = expected.y_allowed[i]
        if not any(a - _TOL <= o.y_m <= b + _TOL for a, b in ivals):
            by = min(min(abs(o.y_m - a), abs(o.y_m - b)) for a, b in ivals)
            out.append(PremiseViolation(i, "band", by, f"y {o.y_m:.2f} m outside {[(round(a, 2), round(b, 2)) for a, b in ivals]}"))
            continue
        band = p.bands[i]
        if band[0] - _TOL <= o.y_m <= band[1] + _TOL:
            continue
        # a lane-keeping vehicle that started a change: into a lane the ego occupied, ahead of
        # the ego, only under MOBIL's criterion
        lane = spec.lane_of(o.y_m)
        if lane in expected.ego_lanes and o.x_m + o.length_m / 2 > ego.x_m - ego.length_m / 2:
            a = _idm_braking_on_follower(max(ego.speed_mps, 0.0), o.speed_mps, o.x_m - ego.x_m)
            if o.x_m <= ego.x_m or a < -_MOBIL_MAX_BRAKING - _TOL:
                out.append(PremiseViolation(i, "cut-in", max(-_MOBIL_MAX_BRAKING - a, 0.0),
                                            f"entered the ego's lane {lane} {o.x_m - ego.x_m:.1f} m ahead: IDM braking "
                                            f"{a:.2f} m/s² imposed on the ego (MOBIL allows -2)"))
    return tuple(out)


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
