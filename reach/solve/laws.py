"""Closed-loop input laws that the reach can also run compiled.

:class:`BrakeHeadingLaw` is the set version of full braking to a stop with heading hold,
``a = -min(brake, v / T)``, ``delta = -k_psi psi`` (the monitor's backup,
``rta.backup.BrakeInLane``, computes its input sets here): called as ``(period, S)`` it is
an ``inputs`` callable of :func:`reach.reach_bicycle` like any other, and
:func:`reach.reach_bicycle` runs a whole flowpipe of it in one compiled call
(``reach.solve.kernels._flowpipe_kernel``, the same floats) while the compiled path is on.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from reach.sets.zonotope import Zonotope

__all__ = ["BrakeHeadingLaw", "brake_heading_input"]


def brake_heading_input(c: np.ndarray, G: np.ndarray, brake_mps2: float, k_psi: float,
                        period_s: float) -> tuple[np.ndarray, np.ndarray]:
    """``(cu, Gu)``: commands of the law over the state set ``(c, G)`` (4-D), the first ``p``
    columns of ``Gu`` shared with ``G``. Sound: the steering is linear in the heading; the
    acceleration is ``-v / T`` (shared) when the whole speed set is under ``brake * T``, exactly
    ``-brake`` when it is all above, and otherwise the chord of ``min(brake, v / T)`` over the
    speed range (shared) plus an independent term for its gap at the knee (the function is
    concave: between its chord and the chord plus the largest gap)."""
    p = G.shape[1]
    rv = float(np.abs(G[3]).sum())
    v_lo, v_hi = float(c[3]) - rv, float(c[3]) + rv
    knee = brake_mps2 * period_s
    cu = np.zeros(2)
    Gu = np.zeros((2, p + 1))
    if v_hi <= knee:
        cu[0] = -c[3] / period_s
        Gu[0, :p] = -G[3] / period_s
    elif v_lo >= knee:
        cu[0] = -brake_mps2
    else:
        dt, b = period_s, brake_mps2
        lam = (b - v_lo / dt) / (v_hi - v_lo)
        mu = v_lo / dt - lam * v_lo
        dev = b - (lam * knee + mu)
        dev = dev + 1e-12 * (1.0 + abs(dev) + b)
        cu[0] = -(lam * c[3] + mu) - 0.5 * dev
        Gu[0, :p] = -lam * G[3]
        Gu[0, p] = 0.5 * dev
    cu[1] = -k_psi * c[2]
    Gu[1, :p] = -k_psi * G[2]
    return cu, Gu


@dataclass(frozen=True)
class BrakeHeadingLaw:
    """The braking, heading-holding law as an ``inputs`` schedule of :func:`reach.reach_bicycle`:
    ``first`` (a 2-D input set, or None) in period 0, :func:`brake_heading_input` of the period's
    start set after (shared with it)."""

    brake_mps2: float
    k_psi: float
    period_s: float
    first: Zonotope | None = None

    def input_set(self, S: Zonotope) -> Any:
        from reach.solve.bicycle_reach import CorrelatedInputSet

        cu, Gu = brake_heading_input(S.center, S.generators, self.brake_mps2, self.k_psi, self.period_s)
        return CorrelatedInputSet(Zonotope(cu, Gu), shared=S.generators.shape[1])

    def __call__(self, period: int, S: Zonotope) -> Any:
        if self.first is not None and period == 0:
            return self.first
        return self.input_set(S)
