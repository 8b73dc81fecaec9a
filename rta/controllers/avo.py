"""AVO: acceleration-velocity obstacles (van den Berg, Snape, Guy, Manocha, ICRA 2011), the
Table I baseline, adapted to the lane geometry.

Under AVO's control model the ego reaches a new velocity ``v'`` with time constant ``delta``:
``p(t) = p + v' t + delta (v - v')(1 - exp(-t / delta))``. The acceleration-velocity obstacle of
another vehicle (taken at constant velocity) is the set of ``v'`` whose trajectory overlaps the
vehicle's footprint, inflated by a margin, within the horizon ``tau``. AVO picks, among sampled
new velocities, the one outside every obstacle and inside the road that is closest to the
preferred velocity (``v_target`` along the road, a lateral velocity toward the target lane);
when none is free, the one whose first collision is latest. The command follows ``v'``: the
acceleration ``(|v'| - v) / delta``, the steering that turns the heading toward ``v'`` within
a second (through the kinematic bicycle). Soft, reactive and without a safety certificate: a
baseline, as in the paper.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from reach import Interval
from rta.constants import LANE_WIDTH_M
from rta.controllers.base import ActuatorLimits
from rta.world import WorldSet, WorldState

__all__ = ["Avo", "AvoConfig"]


@dataclass(frozen=True)
class AvoConfig:
    tau_s: float = 3.0
    delta_s: float = 0.5
    v_target_mps: float = 20.0
    speed_max_mps: float = 20.0
    target_lane: int = 1
    lanes: int = 3
    lane_width_m: float = LANE_WIDTH_M
    lateral_gain_per_s: float = 0.6
    lateral_speed_max_mps: float = 2.0
    margin_m: float = 0.5
    headway_s: float = 0.0  # extra longitudinal margin ahead of the ego: headway * ego speed
    range_m: float = 80.0
    lr_m: float = 2.5
    heading_time_s: float = 1.0
    speeds: int = 21
    laterals: int = 13
    actuators: ActuatorLimits = field(default_factory=ActuatorLimits)


class Avo:
    """The AVO baseline controller (see the module docstring)."""

    name = "avo"

    def __init__(self, config: AvoConfig | None = None) -> None:
        self.config = config or AvoConfig()
        c = self.config
        sp = np.linspace(0.0, c.speed_max_mps, c.speeds)
        lat = np.linspace(-c.lateral_speed_max_mps, c.lateral_speed_max_mps, c.laterals)
        self._cand = np.array([(s, w) for s in sp for w in lat])  # (vx', vy')
        self._t = np.linspace(0.25, c.tau_s, int(round(c.tau_s / 0.25)))

    def command(self, world: WorldState) -> tuple[float, float]:
        c = self.config
        ego = world.ego
        v = np.array([ego.speed_mps * math.cos(ego.heading_rad), ego.speed_mps * math.sin(ego.heading_rad)])
        y_goal = c.target_lane * c.lane_width_m
        pref = np.array([c.v_target_mps, float(np.clip(c.lateral_gain_per_s * (y_goal - ego.y_m),
                                                        -c.lateral_speed_max_mps, c.lateral_speed_max_mps))])
        V = self._cand  # (n, 2)
        t = self._t  # (m,)
        blend = c.delta_s * (1.0 - np.exp(-t / c.delta_s))  # (m,)
        # ego displacement for each candidate and time: v' t + delta (v - v')(1 - e^{-t/delta})
        disp = V[:, None, :] * t[None, :, None] + (v[None, None, :] - V[:, None, :]) * blend[None, :, None]  # (n, m, 2)
        first_hit = np.full(len(V), np.inf)
        y = ego.y_m + disp[..., 1]
        half_w = ego.width_m / 2
        off = (y - half_w < -c.lane_width_m / 2) | (y + half_w > (c.lanes - 0.5) * c.lane_width_m)
        for o in world.others:
            if abs(o.x_m - ego.x_m) > c.range_m:
                continue
            vo = np.array([o.speed_mps * math.cos(o.heading_rad), o.speed_mps * math.sin(o.heading_rad)])
            rel = (
                np.array([o.x_m - ego.x_m, o.y_m - ego.y_m])[None, None, :] + vo[None, None, :] * t[None, :, None]
            ) - disp
            hx = 0.5 * (ego.length_m + o.length_m) + c.margin_m
            ahead = rel[..., 0] > 0
            hit = (np.where(ahead, rel[..., 0] < hx + c.headway_s * ego.speed_mps, -rel[..., 0] < hx)) & \
                  (np.abs(rel[..., 1]) < 0.5 * (ego.width_m + o.width_m) + c.margin_m)
            any_hit = hit.any(axis=1)
            ft = np.where(any_hit, t[np.argmax(hit, axis=1)], np.inf)
            first_hit = np.minimum(first_hit, ft)
        free = np.isinf(first_hit) & ~off.any(axis=1)
        cost = np.linalg.norm(V - pref[None, :], axis=1)
        if free.any():
            k = int(np.argmin(np.where(free, cost, np.inf)))
        else:  # no free velocity: the latest first collision, then the preference
            score = np.where(off.any(axis=1), -1.0, np.where(np.isinf(first_hit), c.tau_s + 1, first_hit))
            best = np.flatnonzero(score == score.max())
            k = int(best[np.argmin(cost[best])])
        vn = V[k]
        lim = c.actuators
        accel = float(
            np.clip((float(np.hypot(*vn)) - ego.speed_mps) / c.delta_s, lim.accel_min_mps2, lim.accel_max_mps2)
        )
        psi_goal = math.atan2(vn[1], max(vn[0], 0.5))
        omega = (psi_goal - ego.heading_rad) / c.heading_time_s
        sp = max(ego.speed_mps, 1.0)
        sin_beta = float(np.clip(omega * c.lr_m / sp, -0.99, 0.99))
        steer = math.atan(2.0 * math.tan(math.asin(sin_beta)))
        return accel, float(np.clip(steer, -lim.steering_max_rad, lim.steering_max_rad))

    def command_set(self, world_set: WorldSet) -> Interval:
        """A black box here: the actuator box (sound, vacuous)."""
        return self.config.actuators.box()
