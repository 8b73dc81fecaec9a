"""The stopped-invariance lemma's premises, checked on the prediction the monitor uses.

The lemma (``proofs/theorem1.md``, proved over the reals by ``proofs.theorem1._lemma_stopped``):
an ego standing still that keeps the clearance at its stop from each front vehicle's occupancy
*for all later times* — its lower x bound at the stop, its lateral range once it has reached its
lane band (``SafetySpec.check(..., standing_tail=True)``) — keeps it for ever. Its premises are
properties of :func:`rta.spec.prediction.predict_others`, not of the world:

* **x has its infimum at one of two times**: from any time ``t1`` up to ``SATURATED_BY_S`` (a
  stop comes within 6 s) on, a vehicle's predicted lower x bound stays above the lower of its
  value at ``t1`` and the tail's far value — the prediction at ``SafetySpec.STANDING_TAIL_S``
  computed as the tail computes it: on the decision's shared grid (``SafetySpec.prediction_grid``,
  0.1 s sub-steps to 8 s, then ``STANDING_TAIL_S``) or on ``[0, STANDING_TAIL_S]`` (driving vehicles:
  non-decreasing, speeds ``>= 0``; a crashed vehicle rolls back by at most its speed, ``a = -v``,
  within seconds; the chain and the crashed push follow the vehicle ahead);
* **the band is reached and kept**: from any such ``t1`` on, the predicted lateral range stays
  in the hull of its range at ``t1`` and the far one (it only widens, and has reached its band
  by then).

``check_stopped`` checks both over cells of standing-ego worlds — the other vehicle's position
along the road × its speed (a box each), its lane (the ego's, left, right), heading (straight,
toward the ego's lane, away), alone or behind a standing or a crashed vehicle, with the lanes
beside the ego blind or not — on a time grid (0.1 s to 10 s, then 1 s to ``HORIZON_S``). Evidence
kind: set-based prediction, sampled in time (between grid points the bounds are the same closed
forms).
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from reach import Interval
from rta.constants import LANE_WIDTH_M
from rta.world import VehicleState, WorldSet, WorldState

__all__ = ["StoppedResult", "check_stopped", "HORIZON_S", "SATURATED_BY_S"]

HORIZON_S = 600.0
SATURATED_BY_S = 10.0
_GRID = np.concatenate([np.arange(0.0, SATURATED_BY_S, 0.1), np.arange(SATURATED_BY_S, HORIZON_S + 1e-9, 1.0)])


@dataclass
class StoppedResult:
    holds: bool
    cells: int = 0
    violations: list[dict[str, Any]] = field(default_factory=list)

    def to_dict(self) -> dict[str, Any]:
        return {"obligation": "stopped-invariance lemma: premises on the prediction", "holds": self.holds,
                "cells": self.cells, "violations": self.violations[:20],
                "evidence": f"set-based prediction over cells, on a time grid to {HORIZON_S:.0f} s"}


def _cell_world(x: tuple[float, float], v: tuple[float, float], lane: int, heading: float, ahead: str | None,
                ego_lane: int = 1) -> WorldSet:
    ego = VehicleState(0.0, LANE_WIDTH_M * ego_lane, 0.0, 0.0, lane=ego_lane)
    xc, vc = 0.5 * (x[0] + x[1]), 0.5 * (v[0] + v[1])
    other = VehicleState(xc, LANE_WIDTH_M * lane, heading, vc, lane=lane)
    boxes = [Interval([x[0], other.y_m, heading, v[0]], [x[1], other.y_m, heading, v[1]])]
    others = [other]
    if ahead is not None:  # a vehicle 12 m ahead of the cell's in its lane, standing or crashed
        lead = VehicleState(x[1] + 12.0, other.y_m, 0.0, 0.0, lane=lane, crashed=ahead == "crashed")
        others.append(lead)
        boxes.append(Interval([lead.x_m, lead.y_m, 0.0, 0.0], [lead.x_m, lead.y_m, 0.0, 0.0]))
    ego_box = Interval([0.0, ego.y_m, 0.0, 0.0], [0.0, ego.y_m, 0.0, 0.0])
    return WorldSet(WorldState(ego, tuple(others)), ego_box, tuple(boxes))


def check_stopped(*, x_step_m: float = 5.0, speeds: tuple[float, ...] = (0.0, 2.0, 6.0, 12.0, 20.0),
                  tol: float = 1e-9) -> StoppedResult:
    """Check the lemma's premises on every cell (see the module docstring)."""
    from reach.errors import InvalidInputError
    from rta.spec import Assumptions, SafetySpec, prediction

    if not (
        x_step_m > 0 and len(speeds) >= 2 and all(b > a >= 0 for a, b in zip(speeds[:-1], speeds[1:], strict=True))
    ):
        raise InvalidInputError(
            f"check_stopped: expected x_step_m > 0 and increasing speeds >= 0, got {x_step_m!r}, {speeds!r}"
        )
    spec, A = SafetySpec(), Assumptions()
    xs = np.arange(-30.0, 60.0, x_step_m)
    res = StoppedResult(holds=True)
    early = np.nonzero(_GRID <= SATURATED_BY_S)[0]  # the stop times the tail may meet
    for x0, (v0, v1), lane, heading, ahead, blind in itertools.product(
            xs, zip(speeds[:-1], speeds[1:], strict=True), (0, 1, 2), (0.0, 0.2, -0.2), (None, "standing", "crashed"),
            (frozenset(), frozenset({0, 2}))):
        ws = _cell_world((float(x0), float(x0 + x_step_m)), (v0, v1), lane, heading, ahead)
        p = prediction.predict_others(ws, spec, A, _GRID, blind_lanes=blind)
        # the far value in both forms the tail reads: the decision's shared prediction (ending
        # at STANDING_TAIL_S) and a prediction at [0, STANDING_TAIL_S]
        fars = [prediction.predict_others(ws, spec, A, grid, blind_lanes=blind)
                for grid in (spec.prediction_grid(0.1, 80), np.array([0.0, spec.STANDING_TAIL_S]))]
        res.cells += 1
        for i in range(len(ws.nominal.others)):
            xlo, ylo, yhi = p.occ_lo[i, :, 0], p.occ_lo[i, :, 1], p.occ_hi[i, :, 1]
            bad = []
            x_later = np.minimum.accumulate(xlo[::-1])[::-1]  # inf of the bound from each grid time on
            y0_later = np.minimum.accumulate(ylo[::-1])[::-1]
            y1_later = np.maximum.accumulate(yhi[::-1])[::-1]
            for far, form in zip(fars, ("shared", "two-point"), strict=True):
                fx, fy0, fy1 = far.occ_lo[i, -1, 0], far.occ_lo[i, -1, 1], far.occ_hi[i, -1, 1]
                low = x_later[early] < np.minimum(xlo[early], fx) - tol
                if np.any(low):
                    bad.append(
                        f"lower x bound below its value and the far one ({form}) after t = {_GRID[early][low][0]:.1f} s"
                    )
                wide = (y0_later[early] < np.minimum(ylo[early], fy0) - tol) | (
                    y1_later[early] > np.maximum(yhi[early], fy1) + tol
                )
                if np.any(wide):
                    bad.append(
                        f"lateral range leaves its hull with the far one ({form}) after t = "
                        f"{_GRID[early][wide][0]:.1f} s"
                    )
            if bad:
                res.holds = False
                res.violations.append(
                    {
                        "x_m": [float(x0), float(x0 + x_step_m)],
                        "speed_mps": [v0, v1],
                        "lane": lane,
                        "heading_rad": heading,
                        "ahead": ahead,
                        "blind_lanes": sorted(blind),
                        "vehicle": i,
                        "why": "; ".join(bad),
                    }
                )
    return res
