"""The certified backup ``BK`` of the monitor (:class:`BrakeInLane`): full braking in the lane to a
stop, and its set version whose commands contain the concrete command of every state of a set."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from reach import CorrelatedInputSet, Zonotope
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
        """The backup's commands over the state set ``S`` (sound, see the class docstring)."""
        c, G = S.center, S.generators
        p = G.shape[1]
        rv = float(np.abs(G[3]).sum())
        v_lo, v_hi = float(c[3]) - rv, float(c[3]) + rv
        knee = self.brake_mps2 * self.period_s
        cu = np.zeros(2)
        Gu = np.zeros((2, p + 1))
        if v_hi <= knee:
            cu[0] = -c[3] / self.period_s
            Gu[0, :p] = -G[3] / self.period_s
        elif v_lo >= knee:
            cu[0] = -self.brake_mps2
        else:
            # f(v) = min(brake, v / dt) is concave: between its chord over [v_lo, v_hi] and
            # the chord plus its largest gap (at the knee); a = -f(v) shares v's generators
            dt, b = self.period_s, self.brake_mps2
            lam = (b - v_lo / dt) / (v_hi - v_lo)
            mu = v_lo / dt - lam * v_lo
            dev = b - (lam * knee + mu)
            dev = dev + 1e-12 * (1.0 + abs(dev) + b)
            cu[0] = -(lam * c[3] + mu) - 0.5 * dev
            Gu[0, :p] = -lam * G[3]
            Gu[0, p] = 0.5 * dev
        cu[1] = -self.k_psi * c[2]
        Gu[1, :p] = -self.k_psi * G[2]
        return CorrelatedInputSet(Zonotope(cu, Gu), shared=p)
