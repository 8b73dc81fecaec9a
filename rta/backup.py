"""The certified backup ``BK`` of the monitor (:class:`BrakeInLane`): full braking in the lane to a
stop, and its set version whose commands contain the concrete command of every state of a set."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from reach import CorrelatedInputSet, Zonotope
from reach.solve.laws import BrakeHeadingLaw
from rta.constants import POLICY_PERIOD_S
from rta.controllers.base import ActuatorLimits
from rta.world import WorldState

__all__ = ["BrakeInLane"]


@dataclass(frozen=True)
class BrakeInLane:
    """The certified backup ``BK``: ``a = -min(brake, v / Δt)`` (full braking, and in the last
    period exactly the deceleration that stops at its end), steering ``δ = -k_psi psi``
    (heading hold toward the road's direction).

    Its set version (:meth:`input_set`) contains the concrete command of every state of the
    set: the steering is linear in the heading (it shares the state set's generators); the
    acceleration is ``-v / Δt`` (shared) when the whole speed set is under ``brake * Δt``,
    exactly ``-brake`` when it is all above, and otherwise the chord of ``min(brake, v / Δt)``
    over the speed range (shared) plus an independent term for its gap at the knee.
    """

    brake_mps2: float = 5.0
    k_psi: float = 0.8
    period_s: float = POLICY_PERIOD_S
    limits: ActuatorLimits = field(default_factory=ActuatorLimits)

    name = "brake-in-lane"

    def command(self, world: WorldState) -> tuple[float, float]:
        ego = world.ego
        a = -min(self.brake_mps2, ego.speed_mps / self.period_s)
        d = -self.k_psi * ego.heading_rad
        return float(a), float(np.clip(d, -self.limits.steering_max_rad, self.limits.steering_max_rad))

    def input_set(self, S: Zonotope) -> CorrelatedInputSet:
        """The backup's commands over the state set ``S`` (sound, see the class docstring;
        :func:`reach.solve.laws.brake_heading_input`)."""
        return self.law().input_set(S)

    def law(self, first: Zonotope | None = None) -> BrakeHeadingLaw:
        """The set law as a reach schedule (``first``: period 0's input set), which the reach runs
        compiled."""
        return BrakeHeadingLaw(self.brake_mps2, self.k_psi, self.period_s, first)
