"""The phi_safe set check as it was before it was vectorised over vehicles and sub-steps
(``rta.spec.safety.SafetySpec.check`` at commit 96a359d, with its ``_standing_tail`` and the
then ``rta.spec.prediction.blind_lanes``): the reference the fast check is compared with, bit for
bit, in ``tests/rta/test_spec_fast.py``. Not used by the package."""

from __future__ import annotations

from typing import Any

import numpy as np

from reach import Flowpipe, Interval, Zonotope, clearance, ego_occupancy
from reach.errors import InvalidInputError
from reach.occupancy import ego_occupancy_hulls
from reach.solve.problem import FlowpipeLike
from rta.spec.assumptions import Assumptions
from rta.spec.prediction import PredictionContext
from rta.spec.safety import Verdict, Violation
from rta.world import WorldSet, WorldState


def blind_lanes(road: Any, H_lo: np.ndarray, H_hi: np.ndarray, C_lo: np.ndarray, C_hi: np.ndarray,
                assumptions: Assumptions) -> frozenset[int]:
    """Lanes the ego's occupancy overlaps (rows of ``H_lo``/``H_hi``, the occupancy hulls'
    bounds, y in column 1) at a sub-step where its centre (``C_lo``/``C_hi``, the centre's
    bounds) may lie farther than ``lane_width/2 + lane_visibility_margin_m`` from that
    lane's centre: other vehicles deciding a lane change do not see the ego there."""
    far = road.lane_width_m / 2 + assumptions.lane_visibility_margin_m
    out: set[int] = set()
    for j in range(H_lo.shape[0]):
        for lane in road.lanes_covered(float(H_lo[j, 1]), float(H_hi[j, 1])):
            cl = road.lane_center(lane)
            if max(abs(float(C_lo[j, 1]) - cl), abs(float(C_hi[j, 1]) - cl)) > far:
                out.add(lane)
    return frozenset(out)


def check(self: Any, ego_flowpipe: Flowpipe, world_set: WorldSet | WorldState, assumptions: Assumptions | None = None,
          *, context: PredictionContext | None = None, standing_tail: bool = False) -> Verdict:
    """Whether every ego set of ``ego_flowpipe`` (any flowpipe of the protocol
    ``reach.solve.problem.FlowpipeLike``: zonotope sets as they are, Taylor-model sets by
    their zonotope enclosure) stays in phi_safe at every sub-step,
    against the other vehicles' occupancies predicted from ``world_set`` under
    ``assumptions``. Sound under the assumptions: a ``True`` verdict means no run of the
    flowpipe's model violates R1-R3 at a sub-step. Returns the earliest violation
    (sub-step, vehicle, kind) otherwise. ``context``: the decision's
    :class:`~rta.spec.prediction.PredictionContext`, through which the other vehicles'
    prediction is shared between the checks on the same world set.

    ``standing_tail``: the flowpipe ends with the ego standing (the backup's stop), and the
    check covers every time after it too — the stopped-invariance lemma's premise
    (``proofs/theorem1.md``): the last set against each front vehicle's occupancy over all
    later times: ``x`` above the lower of its lower x bounds at the stop and at
    ``STANDING_TAIL_S`` (a crashed vehicle may still roll back after the stop; the bound
    never goes below both), ``y`` in the hull of its lateral ranges at those two times (its
    lane band, which the range at the stop may not have reached yet). A violation there is reported at the last
    sub-step
    with the kind ``"standing"``.
    """
    if isinstance(ego_flowpipe, Flowpipe):
        step_sets = ego_flowpipe.step_sets
    elif isinstance(ego_flowpipe, FlowpipeLike):
        # a Taylor-model flowpipe (reach.TaylorFlowpipe): each set by its zonotope enclosure
        step_sets = [S if isinstance(S, Zonotope) else S.to_zonotope() for S in ego_flowpipe.step_sets]
    else:
        raise InvalidInputError(
            "SafetySpec.check: expected a flowpipe (reach.Flowpipe or reach.TaylorFlowpipe), got "
            f"{type(ego_flowpipe).__name__}"
        )
    if isinstance(world_set, WorldState):
        world_set = WorldSet.around(world_set)
    if not isinstance(world_set, WorldSet):
        raise InvalidInputError(
            f"SafetySpec.check: expected a WorldSet or WorldState, got {type(world_set).__name__}"
        )
    A = assumptions if assumptions is not None else Assumptions()
    world = world_set.nominal
    ego = world.ego
    times = ego_flowpipe.times_s
    H_lo, H_hi = ego_occupancy_hulls(step_sets, ego.length_m, ego.width_m)
    # R1: the road (the interval hull is exact in y: the y-support of the occupancy)
    first: Violation | None = None
    for j in range(len(step_sets)):
        y_lo, y_hi = float(H_lo[j, 1]), float(H_hi[j, 1])
        if y_lo < self.road_y_min_m or y_hi > self.road_y_max_m:
            over = max(self.road_y_min_m - y_lo, y_hi - self.road_y_max_m)
            first = Violation(j, float(times[j]), -1, "off-road", -float(over), 0.0)
            break
    horizon = first.step if first is not None else len(step_sets)
    all_lo = H_lo.min(axis=0)
    all_hi = H_hi.max(axis=0)
    ego_rear0 = float(world_set.ego_set.lower[0]) - ego.length_m / 2
    ego_lanes0 = self.road.lanes_covered(float(H_lo[0, 1]), float(H_hi[0, 1]))
    n = 0
    se = max(world_set.speed_error_mps, A.speed_error_mps)
    pe = max(world_set.position_error_m, A.position_error_m)
    C = np.array([[Z.center[0], Z.center[1]] for Z in step_sets])
    Cr = np.array([np.abs(Z.generators[:2]).sum(axis=1) for Z in step_sets])
    blind = blind_lanes(self.road, H_lo, H_hi, C - Cr, C + Cr, A)
    # a vehicle behind the ego is responsible for its distance in whatever lane it
    # changes into (it has the ego ahead of it): the blind-lane extension is for R2
    front = np.array([float(box.upper[0]) + o.length_m / 2 > ego_rear0
                      for o, box in zip(world.others, world_set.other_sets, strict=True)], dtype=bool)
    pred = self.predict(world_set, A, np.asarray(times, dtype=float), blind, front, context)
    prior = world_set.prior  # the certificate in force still bounds the others (premises.Prior)
    for i, o in enumerate(world.others):
        band = pred.bands[i]
        if front[i]:
            # R2: ahead or beside. Skipped when its occupancy never comes within the
            # clearance of the ego's occupancy in x over the horizon
            o_lo, o_hi = pred.occ_lo[i], pred.occ_hi[i]
            if o_lo[:, 0].min() - all_hi[0] > self.clearance_m or all_lo[0] - o_hi[:, 0].max() > self.clearance_m:
                continue  # (before the nesting: it only narrows the boxes)
            if prior is not None:
                o_lo, o_hi = prior.clip(i, pred.times_s, o_lo, o_hi)
            n += 1
            c = self.clearance_m
            near = np.nonzero(
                (o_lo[:horizon, 0] - H_hi[:horizon, 0] <= c) & (H_lo[:horizon, 0] - o_hi[:horizon, 0] <= c)
                & (o_lo[:horizon, 1] - H_hi[:horizon, 1] <= c) & (H_lo[:horizon, 1] - o_hi[:horizon, 1] <= c)
                & np.all(o_lo[:horizon] <= o_hi[:horizon], axis=1)  # an empty box (Prior.clip): nowhere
            )[0]
            for j in near.tolist():
                occ = ego_occupancy(step_sets[j], ego.length_m, ego.width_m)
                gap = clearance(occ, Interval._trusted_bounds(o_lo[j], o_hi[j])).gap_lower_bound_m
                if gap < self.clearance_m:
                    first = Violation(j, float(times[j]), i, "clearance", gap, self.clearance_m)
                    horizon = j
                    break
        else:
            # R3: the ego entering this follower's lane
            f_lanes = self.road.lanes_covered(band[0] - o.width_m / 2, band[1] + o.width_m / 2)
            if f_lanes & ego_lanes0:
                continue
            n += 1
            # checked where the ego's occupancy enters the lane (the first sub-step that
            # overlaps it after one that does not); from then on the follower is
            # responsible (RSS; the ego brakes at most ego_brake_mps2, rule R4). The entry
            # happened after the previous sub-step: its rear there (lower bound; speeds are
            # >= 0) against the follower's front at this one, the lower speed of the two
            inside = False
            for j in range(horizon):
                now = bool(f_lanes & self.road.lanes_covered(float(H_lo[j, 1]), float(H_hi[j, 1])))
                entering = now and not inside
                inside = now
                if not entering:
                    continue
                jp = max(j - 1, 0)
                S, Sp = step_sets[j].interval_hull(), step_sets[jp].interval_hull()
                v_e_min = max(min(float(S.lower[3]), float(Sp.lower[3])), 0.0)
                v_f = o.speed_mps + se
                front_f = o.x_m + pe + o.length_m / 2 + v_f * float(times[j])
                gap = float(min(H_lo[j, 0], H_lo[jp, 0])) - front_f
                need = self.follower_gap_required_m(v_f, v_e_min)
                if gap < need:
                    first = Violation(j, float(times[j]), i, "cut-in", gap, need)
                    horizon = j
                    break
    if first is None and standing_tail:
        first = _standing_tail(self, step_sets[-1], pred, len(step_sets) - 1, world_set, A, blind, front,
                                   context)
    if first is not None:
        return Verdict(False, first, n)
    return Verdict(True, None, n)


def _standing_tail(
    self: Any,
    final: Any,
    pred: Any,
    step: int,
    world_set: WorldSet,
    A: Assumptions,
    blind: frozenset[int],
    front: np.ndarray,
    context: PredictionContext | None = None,
) -> Violation | None:
    """The standing ego's last set against every front vehicle for all times after the stop
    (see :meth:`check`): ``pred`` is the check's own prediction (its last time is the
    stop), the far values those at ``STANDING_TAIL_S`` of the decision's shared prediction,
    or of a prediction at ``[0, STANDING_TAIL_S]`` (:meth:`far_prediction`; the premises of
    both forms: ``proofs.po_stopped``)."""
    ego = world_set.nominal.ego
    far = self.far_prediction(pred, world_set, A, blind, front, context)
    occ = ego_occupancy(final, ego.length_m, ego.width_m)
    oh = occ.interval_hull()
    o_lo, o_hi = np.asarray(oh.lower, dtype=float), np.asarray(oh.upper, dtype=float)
    c = self.clearance_m
    t_stop = float(pred.times_s[-1])
    for i in np.nonzero(front)[0].tolist():
        x_inf = min(pred.occ_lo[i, -1, 0], far[0][i, 0])  # a crashed vehicle may still roll back
        lo = np.array([x_inf, min(pred.occ_lo[i, -1, 1], far[0][i, 1])])
        hi = np.array([x_inf + 1e6, max(pred.occ_hi[i, -1, 1], far[1][i, 1])])
        earlier = world_set.prior.tail(i, t_stop) if world_set.prior is not None else None
        if earlier is not None:
            # and in the standing-tail region of the certificate in force (premises.Prior)
            lo, hi = np.maximum(lo, earlier[0]), np.minimum(hi, earlier[1])
            if np.any(lo > hi):
                continue  # the model leaves the vehicle nowhere near: no run reaches the ego
        if lo[0] - o_hi[0] > c or lo[1] - o_hi[1] > c or o_lo[1] - hi[1] > c:
            continue  # separated along an axis by more than the clearance: the gap is at least that
        gap = clearance(occ, Interval._trusted_bounds(lo, hi)).gap_lower_bound_m
        if gap < self.clearance_m:
            return Violation(step, t_stop, i, "standing", gap, self.clearance_m)
    return None

