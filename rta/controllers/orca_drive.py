"""ORCA-Drive, the baseline controller (BC): Algorithm 1 of the paper, with hard constraints.

Every prediction period (Δt = 0.5 s), from the *full* world state (rear vehicles included):

1. for each other vehicle B: its reachable velocity set ``V_B`` over Δt — longitudinal speed
   ``v_B ± a_max Δt`` (clipped to the speed bounds) and a lateral velocity bound (small for a
   lane-keeping vehicle, larger for one changing lanes toward the ego) — (Alg. 1 line 4);
2. the velocity obstacle ``VO^τ`` (τ = 2 s) of the Minkowski sum of the two footprints (a
   box: the headings are near the road's), (line 5), and its Minkowski sum with ``V_B``
   (line 6). That set is convex: ``conv(s0 Box ∪ s_max Box) ⊕ V_B`` with ``s0 = 1/τ``;
3. the ORCA half-plane with the ego taking *full* responsibility (IDM traffic does not
   reciprocate): the tangent half-plane of that convex set at the point of its boundary
   nearest the current relative velocity, permitting the side away from it (lines 7-8);
4. the ego's reachable velocity set ``V_A`` under the bicycle constraints (speed change
   ``±5 Δt`` within the speed range, heading change bounded by the steering limit and by a
   heading bound) as half-planes, and the road edges as half-planes (line 10); plus the RSS
   stopping line ``v_x <= v_safe`` of every leader in the ego's lane and in the lane it is
   merging into (braking at the actuator bound after this period stops behind that leader
   braking at the assumptions' bound, with the distances of highway-env's Euler sub-steps);
5. the velocity nearest the preferred one (V_target along the road, toward the preferred
   lane's centre; below the speed of a vehicle that blocks the target lane beside the ego, to
   merge behind it) under all those hard constraints: the incremental 2-D LP of :mod:`lp2d` (lines
   11-12, 20);
6. if infeasible, the weighted sampling fallback over ``V_A`` (lines 13-18): the score of a
   sample is ``W_orca * sum_i min(d_i, 1 m/s) - W_current * |v - v_current|``, ``d_i`` the
   signed distance to ORCA line ``i`` (positive on the permitted side); the best is kept, the
   road edges and the RSS stopping lines staying hard (the least-violating sample if none
   satisfies them);
7. a tracking law from the chosen velocity to (acceleration, steering).

``command_set(world_set)`` is a *structural* bound, sound for any outcome of steps 1-6: the
tracking law clips the chosen speed to ``V_A``'s speed range and its heading to the heading
bound, so the command lies in the image of those clipped ranges over the world set.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from reach import Interval
from reach.errors import InvalidInputError
from rta.controllers import lp2d
from rta.controllers.orca_config import OrcaDriveConfig
from rta.controllers.orca_geometry import (
    box_obstacle_polygon,
    fallback_velocity,
    heading_range,
    nearest_boundary,
    nearest_on_faces,
    speed_range,
    steering_for,
)
from rta.controllers.orca_geometry import box_obstacle_polygon as _box_obstacle_polygon  # noqa: F401  (former names)
from rta.controllers.orca_geometry import closest_on_edge as _closest_on_edge  # noqa: F401
from rta.controllers.orca_geometry import convex_hull as _convex_hull  # noqa: F401
from rta.controllers.orca_geometry import nearest_boundary as _nearest_boundary  # noqa: F401
from rta.controllers.orca_geometry import nearest_on_faces as _nearest_on_faces  # noqa: F401
from rta.controllers.orca_geometry import polygon_edges as _edges  # noqa: F401
from rta.world import VehicleState, WorldSet, WorldState

__all__ = ["OrcaDrive", "OrcaDriveConfig", "OrcaDecision"]


@dataclass(frozen=True)
class OrcaDecision:
    """What one ORCA-Drive decision computed (for plots and tests)."""

    command: tuple[float, float]
    velocity: np.ndarray
    preferred: np.ndarray
    orca_lines: list[lp2d.Line]
    other_lines: list[lp2d.Line]
    feasible: bool
    used_fallback: bool
    stop_lines: list[lp2d.Line] = field(default_factory=list)


class OrcaDrive:
    """ORCA-Drive (Algorithm 1). See the module docstring.

    Args:
        config: an :class:`OrcaDriveConfig` (defaults: Table II).
    """

    name = "orca-drive"

    def __init__(self, config: OrcaDriveConfig | None = None, **overrides: Any) -> None:
        cfg = config if config is not None else OrcaDriveConfig()
        if overrides:
            known = set(OrcaDriveConfig.__dataclass_fields__)
            unknown = set(overrides) - known
            if unknown:
                raise InvalidInputError(
                    f"OrcaDrive: unknown config keys {sorted(unknown)}; expected some of {sorted(known)}"
                )
            from dataclasses import replace

            cfg = replace(cfg, **overrides)
        self.config = cfg
        self._reached_target = False

    # ------------------------------------------------------------------ helpers
    def _lr(self) -> float:
        return self.config.length_m / 2

    def _speed_range(self, v: float) -> tuple[float, float]:
        return speed_range(self.config, v)

    def _heading_range(self, psi: float, v: float) -> tuple[float, float]:
        return heading_range(self.config, psi, v)

    def _lane_speed(self, world: WorldState, lane: int) -> float:
        """Expected speed in ``lane``: V_target if free ahead, else what its leader allows;
        -1 if a vehicle is beside the ego there (not available now)."""
        speed, blocker = self._lane_outlook(world, lane)
        return -1.0 if blocker is not None else speed

    def _lane_outlook(self, world: WorldState, lane: int) -> tuple[float, VehicleState | None]:
        """(expected speed ahead in ``lane``, the vehicle that keeps the ego out of it now or
        None). For a lane other than the ego's, that is a vehicle beside the ego, a leader
        closer than the RSS following gap at the ego's speed, or a follower closer than its
        RSS gap behind the ego (the ego may enter only where both gaps hold)."""
        c = self.config
        ego = world.ego
        yc = lane * c.lane_width_m
        best = c.v_target_mps
        blocker = None
        other_lane = lane != self._lane_of(ego.y_m)
        b_ego = -c.actuators.accel_min_mps2
        b_other = -c.assumptions.accel_min_mps2
        rho = c.period_s
        for o in world.others:
            if abs(o.y_m - yc) > c.lane_width_m / 2:
                continue
            dx = o.x_m - ego.x_m
            gap = abs(dx) - 0.5 * (c.length_m + o.length_m)
            if other_lane:
                if abs(dx) < c.length_m + 3.0:
                    blocker = o
                    continue
                if dx >= 0:
                    need = ego.speed_mps * rho + ego.speed_mps**2 / (2 * b_ego) - o.speed_mps**2 / (2 * b_other)
                else:
                    need = o.speed_mps * rho + o.speed_mps**2 / (2 * b_ego) - ego.speed_mps**2 / (2 * b_ego)
                if gap < max(need, 0.0) + c.clearance_m and (blocker is None or abs(dx) < abs(blocker.x_m - ego.x_m)):
                    blocker = o
            if dx < -c.length_m - 3.0:
                continue
            if dx >= 0:
                slack = max(0.0, gap - o.speed_mps * 1.0 - 5.0)
                best = min(best, o.speed_mps + slack / 4.0)
        return best, blocker

    def _lane_of(self, y_m: float) -> int:
        c = self.config
        return int(min(max(round(y_m / c.lane_width_m), 0), c.lanes - 1))

    def reset(self) -> None:
        """Start a new episode: the target lane is not reached yet."""
        self._reached_target = False

    @property
    def reached_target(self) -> bool:
        return bool(getattr(self, "_reached_target", False))

    def _update_phase(self, world: WorldState) -> None:
        c = self.config
        if c.target_lane is None:
            return
        ego = world.ego
        if abs(ego.y_m - c.target_lane * c.lane_width_m) < 0.5 and abs(ego.heading_rad) < 0.05:
            self._reached_target = True

    def preferred_lane(self, world: WorldState) -> int:
        """The tactical choice among the current and adjacent lanes, by expected speed: until
        the target lane is reached, another lane must promise ``pre_target_margin_mps`` (8 m/s)
        more than the target lane; afterwards ``post_target_margin_mps`` (0.5 m/s) more
        (overtaking, then back), the current lane keeping 0.5 m/s of hysteresis."""
        c = self.config
        cur = self._lane_of(world.ego.y_m)
        target = c.target_lane if c.target_lane is not None else cur
        cands = {cur, max(cur - 1, 0), min(cur + 1, c.lanes - 1)}
        penalty = c.post_target_margin_mps if self.reached_target else c.pre_target_margin_mps
        score = {
            ln: self._lane_speed(world, ln) - (0.0 if ln == target else penalty) + (0.5 if ln == cur else 0.0)
            for ln in cands
        }
        best = max(sorted(cands), key=lambda ln: score[ln])
        if target in cands and score[target] >= score[best] - 1e-9:
            return target
        return best

    def preferred_velocity(self, world: WorldState) -> np.ndarray:
        """Toward the preferred lane's centre (lateral gain, clipped), at V_target — except
        while the target lane is not reached yet and a vehicle beside the ego and ahead of it
        blocks the adjacent target lane: then ``merge_drop_mps`` below that vehicle's speed, so
        that the ego drops behind it and merges (matching its speed would keep it beside)."""
        c = self.config
        ego = world.ego
        lane = self.preferred_lane(world)
        vy = float(
            np.clip(
                c.lateral_gain_per_s * (lane * c.lane_width_m - ego.y_m),
                -c.lateral_speed_max_mps,
                c.lateral_speed_max_mps,
            )
        )
        v_goal = c.v_target_mps
        target = c.target_lane
        if (
            target is not None
            and not self.reached_target
            and lane != target
            and abs(target - self._lane_of(ego.y_m)) == 1
        ):
            _, blocker = self._lane_outlook(world, target)
            if blocker is not None and blocker.x_m >= ego.x_m:
                v_goal = min(v_goal, max(blocker.speed_mps - c.merge_drop_mps, 0.0))
        vx = math.sqrt(max(v_goal**2 - vy**2, 0.0))
        return np.array([vx, vy])

    def _other_band(self, ego: VehicleState, o: VehicleState) -> np.ndarray:
        c = self.config
        A = c.assumptions
        lateral = c.lateral_band_lane_keeping_mps
        if abs(o.heading_rad) > A.lane_change_heading_threshold_rad and math.copysign(
            1.0, o.heading_rad
        ) == math.copysign(1.0, ego.y_m - o.y_m):
            lateral = c.lateral_band_changing_mps
        return np.array([max(A.accel_max_mps2, -A.accel_min_mps2) * c.period_s, lateral])

    def orca_lines(self, world: WorldState) -> list[lp2d.Line]:
        """The ORCA half-planes of every other vehicle within ``range_m`` (Alg. 1 lines 3-9)."""
        c = self.config
        ego = world.ego
        va = ego.velocity
        lines = []
        for o in world.others:
            p = np.array([o.x_m - ego.x_m, o.y_m - ego.y_m])
            if abs(p[0]) > c.range_m:
                continue
            if abs(p[1]) > 1.5 * c.lane_width_m + c.width_m:
                continue
            hx = 0.5 * (c.length_m + o.length_m) + c.clearance_m
            hy = 0.5 * (c.width_m + o.width_m) + c.clearance_m
            vb = o.velocity
            poly = box_obstacle_polygon(p, hx, hy, self._other_band(ego, o), c.tau_s, s_max=20.0)
            v_rel = va - vb
            point, normal, inside = nearest_boundary(poly, v_rel)
            if p[0] > 0 and abs(p[1]) < hy and inside:
                # a leader in the ego's lane: escape by slowing down (the backward faces),
                # not by swerving into the next lane
                face = nearest_on_faces(poly, v_rel, -0.5)
                if face is not None:
                    point, normal = face
            # permitted: normal . (v_A - (v_B + point)) >= 0
            lines.append(lp2d.Line(vb + point, np.array([normal[1], -normal[0]])))
        return lines

    def stopping_lines(self, world: WorldState, lanes: set[int] | None = None) -> list[lp2d.Line]:
        """The RSS stopping line of every leader in the ego's lane band, and of every leader in
        ``lanes`` (the lane the ego is merging into): hard constraints, in the LP and in the
        fallback alike."""
        c = self.config
        ego = world.ego
        out = []
        for o in world.others:
            dx = o.x_m - ego.x_m
            if dx <= 0 or dx > c.range_m:
                continue
            in_band = abs(o.y_m - ego.y_m) < 0.5 * (c.width_m + o.width_m) + 1.0
            if in_band or (
                lanes
                and self._lane_of(o.y_m) in lanes
                and abs(o.y_m - self._lane_of(o.y_m) * c.lane_width_m) < c.lane_width_m / 2
            ):
                out.append(self._stopping_line(ego, o))
        return out

    def _stopping_line(self, ego: VehicleState, o: VehicleState) -> lp2d.Line:
        """RSS: the largest speed ``v_safe`` to reach at the end of this period from which
        braking at ``-accel_min`` stops behind a leader braking at the assumptions' bound:
        ``v_x <= v_safe``.

        Distances are those of highway-env's explicit Euler step (sub-step ``h``, position
        advanced before speed): over the period, from the current speed ``v0`` to ``v1``,
        ``v0 (Δt + h)/2 + v1 (Δt - h)/2``; braking from ``v1`` to a stop, at most
        ``v1²/(2b) + v1 h``. ``v_safe`` is the largest ``v1`` whose sum fits the room (the gap
        less the clearance, plus the leader's stopping distance); 0 if none does. Charging only
        ``v1 Δt`` for the period (as a first version did) let the ego ride the line while
        braking and end up short of room: a crashed vehicle standing in its lane was hit.
        """
        c = self.config
        b = -c.actuators.accel_min_mps2
        bl = -c.assumptions.accel_min_mps2
        gap = (o.x_m - o.length_m / 2) - (ego.x_m + ego.length_m / 2) - c.clearance_m
        room = gap + max(o.speed_mps, 0.0) ** 2 / (2 * bl)
        rho, h = c.period_s, c.period_s / c.substeps
        rest = room - max(ego.speed_mps, 0.0) * (rho + h) / 2
        c1 = (rho + h) / 2
        v_safe = b * (-c1 + math.sqrt(c1 * c1 + 2 * rest / b)) if rest > 0 else 0.0
        return lp2d.Line.from_halfplane([1.0, 0.0], v_safe)

    def _own_lines(self, world: WorldState) -> tuple[list[lp2d.Line], float]:
        """V_A (speed and heading ranges) and the road edges, as half-planes; the disc radius."""
        c = self.config
        ego = world.ego
        v_lo, v_hi = self._speed_range(ego.speed_mps)
        h_lo, h_hi = self._heading_range(ego.heading_rad, ego.speed_mps)
        lines = []
        # heading: v between the rays at h_lo and h_hi
        lines.append(lp2d.Line(np.zeros(2), np.array([math.cos(h_lo), math.sin(h_lo)])))
        lines.append(lp2d.Line(np.zeros(2), -np.array([math.cos(h_hi), math.sin(h_hi)])))
        # minimum speed: along the mid heading, projection >= v_lo * cos(half span)
        hm = 0.5 * (h_lo + h_hi)
        u = np.array([math.cos(hm), math.sin(hm)])
        lines.append(lp2d.Line.from_halfplane(-u, -v_lo * math.cos(0.5 * (h_hi - h_lo))))
        # road: the centre's lateral position after one period stays inside the lanes
        y_lo = -c.lane_width_m / 2 + c.width_m / 2 + c.road_margin_m
        y_hi = (c.lanes - 0.5) * c.lane_width_m - c.width_m / 2 - c.road_margin_m
        lines.append(lp2d.Line.from_halfplane([0.0, 1.0], (y_hi - ego.y_m) / c.period_s))
        lines.append(lp2d.Line.from_halfplane([0.0, -1.0], (ego.y_m - y_lo) / c.period_s))
        return lines, max(v_hi, 1e-3)

    def _fallback(self, world: WorldState, orca: list[lp2d.Line], own: list[lp2d.Line],
                  stops: list[lp2d.Line] | None = None) -> np.ndarray:
        """Alg. 1 lines 13-18 over ``V_A`` (:func:`~rta.controllers.orca_geometry.fallback_velocity`),
        the road lines (the last two of ``own``) and the stopping lines kept hard."""
        ego = world.ego
        speeds = self._speed_range(ego.speed_mps)
        headings = self._heading_range(ego.heading_rad, ego.speed_mps)
        return fallback_velocity(self.config, speeds, headings, ego.velocity, orca, own[-2:], stops)

    # ------------------------------------------------------------------ the controller
    def track(self, world: WorldState, velocity: np.ndarray) -> tuple[float, float]:
        """Tracking law: chosen velocity -> (accel_mps2, steering_rad), with the speed clipped
        to ``V_A``'s range and the heading to the heading bound (what ``command_set`` relies on)."""
        c = self.config
        ego = world.ego
        v_lo, v_hi = self._speed_range(ego.speed_mps)
        speed = float(np.clip(np.hypot(*velocity), v_lo, v_hi))
        heading = float(np.clip(math.atan2(velocity[1], velocity[0]) if np.hypot(*velocity) > 1e-9 else ego.heading_rad,
                                -c.heading_max_rad, c.heading_max_rad))
        act = c.actuators
        accel = float(np.clip((speed - ego.speed_mps) / c.period_s, act.accel_min_mps2, act.accel_max_mps2))
        steering = self._steering_for(heading, ego.heading_rad, ego.speed_mps)
        return accel, steering

    def _steering_for(self, heading_des: float, psi: float, v: float) -> float:
        return steering_for(self.config, heading_des, psi, v)

    def decide(self, world: WorldState) -> OrcaDecision:
        """One full decision with its intermediate sets (Algorithm 1)."""
        if not isinstance(world, WorldState):
            raise InvalidInputError(f"OrcaDrive.decide: expected a WorldState, got {type(world).__name__}")
        self._update_phase(world)
        orca = self.orca_lines(world)
        own, radius = self._own_lines(world)
        pref = self.preferred_velocity(world)
        stops = self.stopping_lines(world, {self.preferred_lane(world)})
        res = lp2d.solve(own + orca + stops, radius, pref)
        if res.feasible:
            v, fb = res.velocity, False
        else:
            v, fb = self._fallback(world, orca, own, stops), True
        cmd = self.track(world, v)
        return OrcaDecision(cmd, v, pref, orca, own, res.feasible, fb, stops)

    def command(self, world: WorldState) -> tuple[float, float]:
        """(accel_mps2, steering_rad) for one world state."""
        return self.decide(world).command

    def command_set(self, world_set: WorldSet) -> Interval:
        """A sound box over (accel_mps2, steering_rad) containing ``command(w)`` for every
        world state ``w`` in ``world_set``.

        Structural, not tight: it holds for any LP or fallback outcome, because the tracking
        law clips the speed to ``[max(v_min, v - 5Δt), min(v_max, v + 5Δt)]`` and the heading
        to ``±heading_max``. Acceleration: ``[max(a_min, (v_min - v_hi)/Δt), min(a_max,
        (v_max - v_lo)/Δt)]``; steering: the image of the heading error range
        ``[-h_max - psi_hi, h_max - psi_lo] / Δt`` through the (monotone) yaw-to-steering map
        at the set's lowest speed, with 0 included when that speed is below 0.5 m/s.
        """
        if not isinstance(world_set, WorldSet):
            raise InvalidInputError(f"OrcaDrive.command_set: expected a WorldSet, got {type(world_set).__name__}")
        c = self.config
        act = c.actuators
        b = world_set.ego_set
        v_lo, v_hi = max(float(b.lower[3]), 0.0), float(b.upper[3])
        psi_lo, psi_hi = float(b.lower[2]), float(b.upper[2])
        a_lo = max(
            act.accel_min_mps2, (max(c.speed_min_mps, v_lo - (-act.accel_min_mps2) * c.period_s) - v_hi) / c.period_s
        )
        a_hi = min(
            act.accel_max_mps2, (min(c.speed_max_mps, v_hi + act.accel_max_mps2 * c.period_s) - v_lo) / c.period_s
        )
        a_lo = min(a_lo, a_hi)
        # steering: monotone in the heading error; the extremes over speed are at the lowest speed
        cands = []
        for v in (max(v_lo, 0.5), v_hi):
            if v_hi < 0.5:
                continue
            cands.append(self._steering_for(-c.heading_max_rad, psi_hi, v))
            cands.append(self._steering_for(c.heading_max_rad, psi_lo, v))
        if v_lo < 0.5 or not cands:
            cands.append(0.0)
        s_lo, s_hi = min(cands), max(cands)
        return Interval([a_lo, s_lo], [a_hi, s_hi])
