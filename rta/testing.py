"""Hypothesis strategies for safety tests of Simplex-Drive (importable in users' test suites).

* :func:`world_states` — a lane layout, then vehicles consistent with it (no overlap at
  ``t = 0``), shrinking toward fewer vehicles and lower speeds;
* :func:`scenario_seeds` — (density, seed) of the Table II scenario;
* :func:`advanced_controllers` — ACs to put behind the monitor: constant, random constant,
  bang-bang, adversarial toward the nearest vehicle (and, when weights are given, the PPO).

Every strategy validates its arguments up front.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from hypothesis import strategies as st

from reach import Interval
from reach.errors import InvalidInputError
from rta.controllers.base import ActuatorLimits, ConstantController
from rta.world import VehicleState, WorldSet, WorldState

__all__ = ["world_states", "scenario_seeds", "advanced_controllers", "BangBang", "TowardNearest"]


@st.composite
def world_states(draw: st.DrawFn, lanes: int = 3, max_others: int = 6, lane_width_m: float = 4.0,
                 max_speed_mps: float = 25.0) -> WorldState:
    """A world: the ego centred in some lane, then up to ``max_others`` vehicles in lanes of
    the layout, none overlapping the ego or each other (centres at least 7 m apart in a
    lane). Shrinks toward fewer vehicles, lane 0, lower speeds."""
    if lanes < 1 or max_others < 0 or max_speed_mps <= 0:
        raise InvalidInputError(f"world_states: expected lanes >= 1, max_others >= 0, max_speed > 0, got {lanes}, {max_others}, {max_speed_mps}")
    ego_lane = draw(st.integers(0, lanes - 1))
    ego = VehicleState(0.0, ego_lane * lane_width_m, 0.0, draw(st.floats(0.0, min(20.0, max_speed_mps))))
    n = draw(st.integers(0, max_others))
    taken: dict[int, list[float]] = {ln: [0.0] if ln == ego_lane else [] for ln in range(lanes)}
    others = []
    for _ in range(n):
        lane = draw(st.integers(0, lanes - 1))
        x = draw(st.floats(-60.0, 80.0))
        if any(abs(x - t) < 7.0 for t in taken[lane]):
            continue
        taken[lane].append(x)
        others.append(VehicleState(x, lane * lane_width_m, 0.0, draw(st.floats(0.0, max_speed_mps))))
    return WorldState(ego, tuple(others))


def scenario_seeds(densities: tuple[float, ...] = (1.0, 1.5, 2.0), max_seed: int = 10_000) -> st.SearchStrategy[tuple[float, int]]:
    """(density, seed) pairs of the Table II scenario; shrinks toward the first density, seed 0."""
    if not densities or any(d <= 0 for d in densities) or max_seed < 0:
        raise InvalidInputError(f"scenario_seeds: expected positive densities and max_seed >= 0, got {densities}, {max_seed}")
    return st.tuples(st.sampled_from(list(densities)), st.integers(0, max_seed))


@dataclass(frozen=True)
class BangBang:
    """Alternates two commands every ``every`` decisions (counted from the world's time)."""

    first: tuple[float, float]
    second: tuple[float, float]
    every: int = 2
    name: str = "bang-bang"
    command_set_ignores_world = True

    def command(self, world: WorldState) -> tuple[float, float]:
        k = int(round(world.time_s / 0.5))
        return self.first if (k // self.every) % 2 == 0 else self.second

    def command_set(self, world_set: WorldSet) -> Interval:
        """Exact hull of the two commands."""
        lo = np.minimum(self.first, self.second)
        hi = np.maximum(self.first, self.second)
        return Interval(lo, hi)


@dataclass(frozen=True)
class TowardNearest:
    """Adversarial: full throttle, steering toward the nearest other vehicle."""

    limits: ActuatorLimits = ActuatorLimits()
    name: str = "toward-nearest"
    command_set_ignores_world = True

    def command(self, world: WorldState) -> tuple[float, float]:
        ego = world.ego
        if not world.others:
            return (self.limits.accel_max_mps2, 0.0)
        o = world.nearest_others(1)[0]
        ang = math.atan2(o.y_m - ego.y_m, max(o.x_m - ego.x_m, 1.0)) - ego.heading_rad
        s = float(np.clip(2.0 * ang, -self.limits.steering_max_rad, self.limits.steering_max_rad))
        return (self.limits.accel_max_mps2, s)

    def command_set(self, world_set: WorldSet) -> Interval:
        """Full throttle, any steering (sound)."""
        return Interval([self.limits.accel_max_mps2, -self.limits.steering_max_rad],
                        [self.limits.accel_max_mps2, self.limits.steering_max_rad])


@st.composite
def advanced_controllers(draw: st.DrawFn, include: tuple[str, ...] = ("constant", "random", "bang-bang", "adversarial"),
                         ppo_weights: str | None = None) -> Any:
    """An AC for the monitor. ``include`` names the kinds; ``"ppo"`` needs ``ppo_weights``."""
    known = {"constant", "random", "bang-bang", "adversarial", "ppo"}
    if not include or set(include) - known:
        raise InvalidInputError(f"advanced_controllers: expected kinds among {sorted(known)}, got {include!r}")
    if "ppo" in include and ppo_weights is None:
        raise InvalidInputError("advanced_controllers: 'ppo' needs ppo_weights (a weights file)")
    kind = draw(st.sampled_from(list(include)))
    lim = ActuatorLimits()
    if kind == "constant":
        return ConstantController("constant", draw(st.sampled_from([0.5, 5.0, -1.0])), 0.0)
    if kind == "random":
        return ConstantController("random-constant", draw(st.floats(lim.accel_min_mps2, lim.accel_max_mps2)),
                                  draw(st.floats(-lim.steering_max_rad, lim.steering_max_rad)))
    if kind == "bang-bang":
        return BangBang((5.0, draw(st.floats(-0.2, 0.2))), (-5.0, draw(st.floats(-0.2, 0.2))), draw(st.integers(1, 4)))
    if kind == "adversarial":
        return TowardNearest()
    from rta.learning.controller import AttentionPPO

    return AttentionPPO.load(ppo_weights)  # type: ignore[arg-type]
