"""Small controllers the property tests and the registry name: :class:`BangBang` (two
commands alternating), :class:`TowardNearest` (adversarial: full throttle toward the nearest
vehicle) and :class:`NoisyController` (another controller's command plus bounded, seeded
noise). Each bounds its commands soundly (``command_set``)."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from reach import Interval
from reach.errors import InvalidInputError
from rta.constants import POLICY_PERIOD_S
from rta.controllers.base import ActuatorLimits
from rta.world import WorldSet, WorldState

__all__ = ["BangBang", "TowardNearest", "NoisyController"]


@dataclass(frozen=True)
class BangBang:
    """Alternates two commands every ``every`` decisions (counted from the world's time)."""

    first: tuple[float, float]
    second: tuple[float, float]
    every: int = 2
    name: str = "bang-bang"
    command_set_ignores_world = True

    def command(self, world: WorldState) -> tuple[float, float]:
        k = int(round(world.time_s / POLICY_PERIOD_S))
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


@dataclass(frozen=True)
class NoisyController:
    """``base``'s command plus bounded, seeded noise (uniform in ``±width``), clipped to the
    actuator box. Its ``command_set`` is ``base.command_set`` widened by ``width`` (sound)."""

    base: Any
    width: tuple[float, float] = (1.0, 0.05)
    seed: int = 0
    limits: ActuatorLimits = ActuatorLimits()

    def __post_init__(self) -> None:
        if len(self.width) != 2 or min(self.width) < 0 or not all(math.isfinite(w) for w in self.width):
            raise InvalidInputError(f"NoisyController: expected width (accel, steering) >= 0, got {self.width!r}")

    @property
    def name(self) -> str:
        return f"{getattr(self.base, 'name', 'ac')}+noise"

    @property
    def command_set_ignores_world(self) -> bool:
        return bool(getattr(self.base, "command_set_ignores_world", False))

    def command(self, world: WorldState) -> tuple[float, float]:
        a, s = self.base.command(world)
        k = int(round(world.time_s / POLICY_PERIOD_S))
        na, ns = np.random.default_rng([self.seed, k]).uniform(-1.0, 1.0, size=2) * np.asarray(self.width)
        lim = self.limits
        return (float(np.clip(a + na, lim.accel_min_mps2, lim.accel_max_mps2)),
                float(np.clip(s + ns, -lim.steering_max_rad, lim.steering_max_rad)))

    def command_set(self, world_set: WorldSet) -> Interval:
        box = self.base.command_set(world_set).interval_hull()
        w = np.asarray(self.width, dtype=float)
        full = self.limits.box()
        return Interval(np.clip(box.lower - w, full.lower, full.upper), np.clip(box.upper + w, full.lower, full.upper))
