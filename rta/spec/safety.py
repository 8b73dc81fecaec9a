"""phi_safe: the safety specification, its responsibility rules, and its checks.

The ego is responsible (after responsibility-sensitive safety) for:

* **R1 road**: its footprint stays on the road (between the outer lane edges);
* **R2 ahead and beside**: it keeps ``clearance_m`` from the predicted occupancy of every
  vehicle whose front is not behind the ego's rear at the decision time (leaders and vehicles
  beside it), predicted under :class:`~rta.spec.assumptions.Assumptions` — including, for a
  lane-keeping vehicle next to a lane the ego may overlap unseen (:meth:`SafetySpec.blind_lanes`),
  a change into that lane;
* **R3 cut-in**: when it enters a lane it did not occupy at the decision time, it has at
  least the follower's safe distance from every vehicle behind it in that lane at the entry
  (``v_f rho_f + v_f^2 / (2 b_f) - v_e^2 / (2 b_e)``, RSS with the follower's reaction time
  and braking, the ego braking at most ``ego_brake_mps2``); from then on the follower is
  responsible, as for any vehicle behind the ego in its lane;
* **R4 braking while followed**: it does not brake harder than ``ego_brake_mps2`` (the
  actuator bound, which the controllers respect by construction).

Vehicles behind the ego in a lane the ego already occupies are responsible for their own
distance. Every guarantee is conditional on the assumptions; docs/assumptions.md has the whole
list.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields
from functools import cached_property
from typing import Any

import numpy as np

from reach import Flowpipe, Interval, Zonotope, clearance, ego_occupancy
from reach.errors import InvalidInputError, UnknownOptionError
from reach.occupancy import ego_occupancy_hulls
from reach.solve.problem import FlowpipeLike
from rta.constants import LANE_WIDTH_M
from rta.spec.assumptions import Assumptions
from rta.road import Road
from rta.spec import prediction
from rta.spec.prediction import PredictionContext, predict_others
from rta.world import VehicleState, WorldSet, WorldState

__all__ = ["SafetySpec", "Verdict", "Violation"]


@dataclass(frozen=True)
class Violation:
    """The first violation of phi_safe found by a check.

    Attributes:
        step: the sub-step index (0 = the decision time).
        time_s: its time relative to the decision.
        vehicle: index into ``world.others`` (-1 for the road).
        kind: ``"off-road"``, ``"clearance"``, ``"cut-in"`` or ``"standing"`` (the standing tail
            after the backup's stop, :meth:`SafetySpec.check`).
        gap_m: the gap lower bound found (negative: the road edge overshoot).
        required_m: the gap the rule requires.
    """

    step: int
    time_s: float
    vehicle: int
    kind: str
    gap_m: float
    required_m: float

    def describe(self) -> str:
        who = "road edge" if self.vehicle < 0 else f"vehicle {self.vehicle}"
        return (
            f"{self.kind} at sub-step {self.step} (t+{self.time_s:.2f} s) against {who}: "
            f"gap {self.gap_m:.2f} m < required {self.required_m:.2f} m"
        )


@dataclass(frozen=True)
class Verdict:
    """The result of :meth:`SafetySpec.check`: ``ok`` iff no violation was found."""

    ok: bool
    violation: Violation | None = None
    checked_vehicles: int = 0

    def describe(self) -> str:
        return "inside phi_safe" if self.ok or self.violation is None else self.violation.describe()


@dataclass(frozen=True)
class SafetySpec:
    """phi_safe for a straight road of ``lanes`` lanes of ``lane_width_m`` (centres at
    ``y = i * lane_width_m``).

    Attributes:
        lanes, lane_width_m: the road.
        clearance_m: rule R2's gap.
        ego_brake_mps2: the ego's guaranteed braking (rules R3, R4; the safe following gap).
        reaction_s: the ego's response time used in the safe following gap (one policy period).
        follower_reaction_s, follower_brake_mps2: rule R3's follower model.
        leader_brake_mps2: the hardest braking of a leader (the assumptions' bound).
    """

    lanes: int = 3
    lane_width_m: float = LANE_WIDTH_M
    clearance_m: float = 0.5
    ego_brake_mps2: float = 5.0
    reaction_s: float = 0.5
    follower_reaction_s: float = 0.5
    follower_brake_mps2: float = 5.0
    leader_brake_mps2: float = 6.0

    def __post_init__(self) -> None:
        if isinstance(self.lanes, bool) or not isinstance(self.lanes, int) or self.lanes < 1:
            raise InvalidInputError(f"SafetySpec: expected lanes an int >= 1, got {self.lanes!r}")
        for f in fields(self):
            v = getattr(self, f.name)
            if f.name != "lanes" and (not isinstance(v, (int, float)) or not math.isfinite(v) or v < 0):
                raise InvalidInputError(f"SafetySpec: expected {f.name} finite and >= 0, got {v!r}")
        if self.ego_brake_mps2 <= 0 or self.follower_brake_mps2 <= 0 or self.leader_brake_mps2 <= 0:
            raise InvalidInputError("SafetySpec: expected positive braking bounds")

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> SafetySpec:
        known = {f.name for f in fields(cls)}
        unknown = set(d) - known
        if unknown:
            raise UnknownOptionError(
                f"SafetySpec.from_dict: unknown keys {sorted(unknown)}; expected some of {sorted(known)}"
            )
        return cls(**d)

    # ------------------------------------------------------------------ geometry
    @cached_property
    def road(self) -> Road:
        """The road these rules hold on (:class:`rta.road.Road`): every lane computation."""
        return Road(self.lanes, self.lane_width_m)

    @property
    def road_y_min_m(self) -> float:
        return self.road.y_min_m

    @property
    def road_y_max_m(self) -> float:
        return self.road.y_max_m

    def lane_center(self, lane: int) -> float:
        return self.road.lane_center(lane)

    def lane_of(self, y_m: float) -> int:
        return self.road.lane_of(y_m)

    def safe_following_gap_m(self, v_follower_mps: float, v_leader_mps: float, *, reaction_s: float | None = None,
                             follower_brake_mps2: float | None = None, leader_brake_mps2: float | None = None) -> float:
        """RSS longitudinal safe distance (rear of the leader to front of the follower):
        ``max(0, v_f rho + v_f^2 / (2 b_f) - v_l^2 / (2 b_l))``."""
        rho = self.reaction_s if reaction_s is None else reaction_s
        bf = self.ego_brake_mps2 if follower_brake_mps2 is None else follower_brake_mps2
        bl = self.leader_brake_mps2 if leader_brake_mps2 is None else leader_brake_mps2
        vf, vl = max(v_follower_mps, 0.0), max(v_leader_mps, 0.0)
        return max(0.0, vf * rho + vf * vf / (2 * bf) - vl * vl / (2 * bl))

    def follower_gap_required_m(self, v_follower_mps: float, v_ego_mps: float) -> float:
        """Rule R3: the gap a follower needs behind the ego (the ego braking at its bound)."""
        return self.safe_following_gap_m(
            v_follower_mps, v_ego_mps, reaction_s=self.follower_reaction_s,
            follower_brake_mps2=self.follower_brake_mps2, leader_brake_mps2=self.ego_brake_mps2,
        )

    def y_band(self, other: VehicleState, assumptions: Assumptions,
               blind_lanes: frozenset[int] | set[int] = frozenset()) -> tuple[tuple[float, float], bool]:
        """:func:`rta.spec.prediction.y_band` on this spec's road."""
        return prediction.y_band(self.road, other, assumptions, blind_lanes)

    def blind_lanes(self, H_lo: np.ndarray, H_hi: np.ndarray, C_lo: np.ndarray, C_hi: np.ndarray,
                    assumptions: Assumptions) -> frozenset[int]:
        """:func:`rta.spec.prediction.blind_lanes` on this spec's road."""
        return prediction.blind_lanes(self.road, H_lo, H_hi, C_lo, C_hi, assumptions)

    # ------------------------------------------------------------------ point checks
    def explain(self, world: WorldState) -> Verdict:
        """phi_safe for one world state: R1 (footprint on the road), no overlap with any
        vehicle, and R2's clearance to every vehicle not behind the ego."""
        if not isinstance(world, WorldState):
            raise InvalidInputError(f"SafetySpec.explain: expected a WorldState, got {type(world).__name__}")
        ego = world.ego
        ys = ego.corners()[:, 1]
        if ys.min() < self.road_y_min_m or ys.max() > self.road_y_max_m:
            over = max(self.road_y_min_m - ys.min(), ys.max() - self.road_y_max_m)
            return Verdict(False, Violation(0, 0.0, -1, "off-road", -float(over), 0.0))
        rear = ego.x_m - ego.length_m / 2
        reach_r = 0.5 * math.hypot(ego.length_m, ego.width_m)
        n = 0
        for i, o in enumerate(world.others):
            if (
                math.hypot(o.x_m - ego.x_m, o.y_m - ego.y_m)
                > reach_r + 0.5 * math.hypot(o.length_m, o.width_m) + self.clearance_m
            ):
                continue
            n += 1
            gap = ego.gap_m(o)
            responsible = o.x_m + o.length_m / 2 > rear
            need = self.clearance_m if responsible else 0.0
            if gap <= 0.0 or (responsible and gap < need):
                return Verdict(False, Violation(0, 0.0, i, "clearance", gap, need), n)
        return Verdict(True, None, n)

    def is_safe(self, world: WorldState) -> bool:
        """Whether one world state is in phi_safe (see :meth:`explain`)."""
        return self.explain(world).ok

    def initial_state_ok(self, world: WorldState) -> Verdict:
        """Theorem 1's condition (1) for a scenario's initial state, by the spec's own rules:
        in phi_safe, and every leader in a lane the ego occupies at the RSS safe following
        gap (so that braking at ``ego_brake_mps2`` avoids it whatever it does within the
        assumptions)."""
        v = self.explain(world)
        if not v.ok:
            return v
        ego = world.ego
        ego_lanes = self.road.lanes_covered(ego.y_m - ego.width_m / 2, ego.y_m + ego.width_m / 2)
        for i, o in enumerate(world.others):
            if o.x_m <= ego.x_m:
                continue
            if not (self.road.lanes_covered(o.y_m - o.width_m / 2, o.y_m + o.width_m / 2) & ego_lanes):
                continue
            gap = (o.x_m - o.length_m / 2) - (ego.x_m + ego.length_m / 2)
            need = self.safe_following_gap_m(ego.speed_mps, o.speed_mps) + self.clearance_m
            if gap < need:
                return Verdict(False, Violation(0, 0.0, i, "clearance", gap, need), v.checked_vehicles)
        return v

    def lanes_covered(self, y_lo: float, y_hi: float) -> set[int]:
        """The lanes that the band ``[y_lo, y_hi]`` overlaps (:meth:`rta.road.Road.lanes_covered`)."""
        return self.road.lanes_covered(y_lo, y_hi)

    # ------------------------------------------------------------------ set check
    _CACHE_SUBSTEPS = prediction.GRID_SUBSTEPS
    STANDING_TAIL_S = prediction.STANDING_TAIL_S  #: :data:`rta.spec.prediction.STANDING_TAIL_S`

    def predict(self, world_set: WorldSet, A: Assumptions, times: np.ndarray, blind: frozenset[int],
                front: np.ndarray, context: PredictionContext | None = None) -> prediction.OthersPrediction:
        """The other vehicles' prediction at ``times``: from ``context`` (the decision's
        :class:`~rta.spec.prediction.PredictionContext`) when it serves this world set and
        model, else computed."""
        if context is not None and context.serves(world_set, A):
            return context.prefix(times, blind, front)
        return predict_others(world_set, self.road, A, times, blind_lanes=blind, blind_mask=front)

    def far_prediction(self, pred: prediction.OthersPrediction, world_set: WorldSet, A: Assumptions,
                       blind: frozenset[int], front: np.ndarray,
                       context: PredictionContext | None = None) -> tuple[np.ndarray, np.ndarray]:
        """The occupancy boxes ``(lo, hi)``, shape ``(n, 2)``, at ``STANDING_TAIL_S``: from the
        decision's shared prediction when the check's prediction came from it
        (:meth:`PredictionContext.far`), else from a prediction at ``[0, STANDING_TAIL_S]``."""
        if context is not None and context.serves(world_set, A):
            return context.far(pred, blind, front)
        return prediction.far_prediction(world_set, self.road, A, blind, front)

    def prediction_grid(self, dt_s: float, substeps: int, t0_s: float = 0.0) -> np.ndarray:
        """:func:`rta.spec.prediction.prediction_grid`."""
        return prediction.prediction_grid(dt_s, substeps, t0_s)

    def check(self, ego_flowpipe: Flowpipe, world_set: WorldSet | WorldState, assumptions: Assumptions | None = None,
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
        off = np.nonzero((H_lo[:, 1] < self.road_y_min_m) | (H_hi[:, 1] > self.road_y_max_m))[0]
        if off.size:
            j = int(off[0])
            y_lo, y_hi = float(H_lo[j, 1]), float(H_hi[j, 1])
            over = max(self.road_y_min_m - y_lo, y_hi - self.road_y_max_m)
            first = Violation(j, float(times[j]), -1, "off-road", -float(over), 0.0)
        horizon = first.step if first is not None else len(step_sets)
        all_lo = H_lo.min(axis=0)
        all_hi = H_hi.max(axis=0)
        ego_rear0 = float(world_set.ego_set.lower[0]) - ego.length_m / 2
        ego_lanes0 = self.road.lanes_covered(float(H_lo[0, 1]), float(H_hi[0, 1]))
        el_first, el_last = self.road.lanes_covered_ranges(H_lo[:, 1], H_hi[:, 1])
        n = 0
        se = max(world_set.speed_error_mps, A.speed_error_mps)
        pe = max(world_set.position_error_m, A.position_error_m)
        C = np.array([[Z.center[0], Z.center[1]] for Z in step_sets])
        Cr = np.array([np.abs(Z.generators[:2]).sum(axis=1) for Z in step_sets])
        blind = self.blind_lanes(H_lo, H_hi, C - Cr, C + Cr, A)
        # a vehicle behind the ego is responsible for its distance in whatever lane it
        # changes into (it has the ego ahead of it): the blind-lane extension is for R2
        front = np.array([float(box.upper[0]) + o.length_m / 2 > ego_rear0
                          for o, box in zip(world.others, world_set.other_sets, strict=True)], dtype=bool)
        pred = self.predict(world_set, A, np.asarray(times, dtype=float), blind, front, context)
        prior = world_set.prior  # the certificate in force still bounds the others (premises.Prior)
        c = self.clearance_m
        if world.others:
            # R2's skip for every vehicle at once: its occupancy never within the clearance of
            # the ego's in x over the horizon (before the nesting: it only narrows the boxes)
            apart = ((pred.occ_lo[:, :, 0].min(axis=1) - all_hi[0] > c)
                     | (all_lo[0] - pred.occ_hi[:, :, 0].max(axis=1) > c))
        for i, o in enumerate(world.others):
            band = pred.bands[i]
            if front[i]:
                # R2: ahead or beside
                if apart[i]:
                    continue
                o_lo, o_hi = pred.occ_lo[i], pred.occ_hi[i]
                if prior is not None:
                    o_lo, o_hi = prior.clip(i, pred.times_s, o_lo, o_hi)
                n += 1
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
                if not f_lanes or horizon == 0:
                    continue
                # checked where the ego's occupancy enters the lane (the first sub-step that
                # overlaps it after one that does not); from then on the follower is
                # responsible (RSS; the ego brakes at most ego_brake_mps2, rule R4). The entry
                # happened after the previous sub-step: its rear there (lower bound; speeds are
                # >= 0) against the follower's front at this one, the lower speed of the two
                f_lo, f_hi = min(f_lanes), max(f_lanes)
                now = (el_first[:horizon] <= f_hi) & (el_last[:horizon] >= f_lo) & (el_first[:horizon] <= el_last[:horizon])
                entering = now.copy()
                entering[1:] &= ~now[:-1]
                for j in np.nonzero(entering)[0].tolist():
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
            first = self._standing_tail(step_sets[-1], pred, len(step_sets) - 1, world_set, A, blind, front,
                                       context)
        if first is not None:
            return Verdict(False, first, n)
        return Verdict(True, None, n)

    def _standing_tail(
        self,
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
        for i in _tail_candidates(pred, far, front, o_lo, o_hi, c):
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


def _tail_candidates(pred: Any, far: tuple[np.ndarray, np.ndarray], front: np.ndarray, o_lo: np.ndarray,
                     o_hi: np.ndarray, c: float) -> list[int]:
    """The front vehicles whose standing-tail region (:meth:`SafetySpec._standing_tail`, before the
    nesting, which only narrows it) comes within ``c`` of the standing ego's box along each axis the
    tail tests: the others are skipped there. All at once, Python's min/max elementwise."""
    F = np.nonzero(front)[0]
    if F.size == 0:
        return []
    a, b = pred.occ_lo[F, -1, 0], far[0][F, 0]
    x_inf = np.where(b < a, b, a)
    a, b = pred.occ_lo[F, -1, 1], far[0][F, 1]
    y_lo = np.where(b < a, b, a)
    a, b = pred.occ_hi[F, -1, 1], far[1][F, 1]
    y_hi = np.where(b > a, b, a)
    return F[~((x_inf - o_hi[0] > c) | (y_lo - o_hi[1] > c) | (o_lo[1] - y_hi > c))].tolist()
