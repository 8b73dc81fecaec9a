"""Taylor-model reachability of highway-env's bicycle: ``reach_bicycle_taylor``.

Same semantics as :func:`reach.reach_bicycle` with ``integration="euler"`` (every run of
``Vehicle.step`` with the input held over each period at some value of that period's box),
for box inputs and an initial zonotope. The state after every sub-step is a
:class:`~reach.sets.taylor.TaylorModelSet` over the factors

* one per generator of the initial set,
* per period, one for the acceleration and one for ``beta = arctan(tan(delta) / 2)``: the
  map from the (saturated) steering to ``beta`` is monotone, so a steering interval is
  exactly a ``beta`` interval, and ``beta`` enters affinely.

Each Euler sub-step is evaluated in Taylor-model arithmetic (``cos`` / ``sin`` by their series
with the Lagrange remainder, products truncated at the degree with the rest bounded), so
products such as ``v * theta`` and ``v * theta**2`` stay exact polynomials in the factors
instead of intervals over the set's hull: where the heading spreads (long horizons, wide
steering boxes), the positions then bend as the vehicle's do.

The motion between sub-steps (each run's segment between consecutive states, the meaning of
``Flowpipe.interval_sets`` for euler) is bounded by :meth:`TaylorFlowpipe.interval_support_upper`
and :meth:`TaylorFlowpipe.interval_outer_polygon`.

Scope: the speed saturation of ``clip_actions`` is not modelled, so the speed set must stay
inside ``[min_speed, max_speed]`` at every sub-step (otherwise :class:`SetTooLargeError` is
raised: use :func:`reach.reach_bicycle`, which encloses both branches).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from reach._validate import check_positive_float, check_positive_int
from reach.bicycle.params import BicycleParams
from reach.errors import InvalidInputError, SetTooLargeError, ShapeError
from reach.sets.taylor import TaylorModel, TaylorModelSet, basis
from reach.sets.zonotope import Interval, Zonotope

__all__ = ["reach_bicycle_taylor", "TaylorFlowpipe", "SetTooLargeError"]


@dataclass
class TaylorFlowpipe:
    """The result of :func:`reach_bicycle_taylor`.

    Attributes:
        step_sets: ``periods * substeps + 1`` Taylor-model sets over (x_m, y_m, heading_rad,
            speed_mps), the initial set first.
        times_s: the time of each step set.
        factors: the number of factors (initial generators + 2 per period).
        degree: the polynomial degree.
    """

    step_sets: list[TaylorModelSet]
    times_s: np.ndarray
    factors: int
    degree: int
    policy_period_s: float
    substeps: int
    params: BicycleParams

    initial_center: np.ndarray
    initial_generators: np.ndarray
    input_boxes: list[tuple[float, float, float, float]]

    @property
    def final_set(self) -> TaylorModelSet:
        return self.step_sets[-1]

    @property
    def dt_s(self) -> float:
        return self.policy_period_s / self.substeps

    def interval_support_upper(self, j: int, direction: Any, **kw: Any) -> float:
        """A sound upper bound on ``direction . s`` over the motion between sub-steps ``j`` and
        ``j + 1`` (each run's segment between its two states, as ``Flowpipe.interval_sets``):
        linear along the segment, so the larger of the two step sets' bounds."""
        if not (isinstance(j, (int, np.integer)) and 0 <= j < len(self.step_sets) - 1):
            raise InvalidInputError(
                f"TaylorFlowpipe.interval_support_upper: expected j in [0, {len(self.step_sets) - 2}], got {j!r}"
            )
        return max(
            self.step_sets[j].support_upper(direction, **kw).upper,
            self.step_sets[j + 1].support_upper(direction, **kw).upper,
        )

    def interval_outer_polygon(self, j: int, dims: tuple[int, int] = (0, 1), **kw: Any) -> Any:
        """A convex polygon containing the motion between sub-steps ``j`` and ``j + 1`` on
        ``dims``: the convex hull of the two step sets' outer polygons."""
        if not (isinstance(j, (int, np.integer)) and 0 <= j < len(self.step_sets) - 1):
            raise InvalidInputError(
                f"TaylorFlowpipe.interval_outer_polygon: expected j in [0, {len(self.step_sets) - 2}], got {j!r}"
            )
        a = self.step_sets[j].outer_polygon(dims, **kw)
        b = self.step_sets[j + 1].outer_polygon(dims, **kw)
        return a.union(b).convex_hull

    def realize(self, factors: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The concrete run a factor point stands for: ``factors`` of shape ``(k, self.factors)``
        in ``[-1, 1]`` -> initial states ``(k, 4)`` and inputs ``(k, periods, 2)`` (accel,
        steering), with ``steering = arctan(2 tan beta)`` (the inverse of the ``beta`` map)."""
        F = np.atleast_2d(np.asarray(factors, dtype=float))
        if F.shape[1] != self.factors:
            raise ShapeError(f"TaylorFlowpipe.realize: expected factors of shape (k, {self.factors}), got {F.shape}")
        if np.any(np.abs(F) > 1.0):
            raise InvalidInputError("TaylorFlowpipe.realize: expected factors in [-1, 1]")
        n0 = self.initial_generators.shape[1]
        X0 = self.initial_center + F[:, :n0] @ self.initial_generators.T
        U = np.empty((F.shape[0], len(self.input_boxes), 2))
        for k, (a0, a1, b0, b1) in enumerate(self.input_boxes):
            U[:, k, 0] = (a0 + a1) / 2.0 + (a1 - a0) / 2.0 * F[:, n0 + 2 * k]
            beta = (b0 + b1) / 2.0 + (b1 - b0) / 2.0 * F[:, n0 + 2 * k + 1]
            U[:, k, 1] = np.arctan(2.0 * np.tan(beta))
        return X0, U


def _beta_interval(lo: float, hi: float, p: BicycleParams) -> tuple[float, float]:
    s = p.steering_max_rad
    lo, hi = min(max(lo, -s), s), min(max(hi, -s), s)
    b0 = math.atan(0.5 * math.tan(lo))
    b1 = math.atan(0.5 * math.tan(hi))
    return math.nextafter(math.nextafter(b0, -math.inf), -math.inf), math.nextafter(
        math.nextafter(b1, math.inf), math.inf
    )


def reach_bicycle_taylor(
    initial: Zonotope,
    inputs: Interval | Sequence[Interval],
    periods: int,
    *,
    policy_period_s: float = 0.5,
    substeps: int = 5,
    params: BicycleParams | None = None,
    degree: int = 3,
) -> TaylorFlowpipe:
    """Over-approximate every state of highway-env's bicycle by Taylor models.

    Args:
        initial: a 4-D zonotope (or interval) over (x_m, y_m, heading_rad, speed_mps).
        inputs: one 2-D box over (accel_mps2, steering_rad) for every period, or one per period.
        periods: policy periods (>= 1).
        policy_period_s, substeps, params: as :func:`reach.reach_bicycle` (euler semantics).
        degree: polynomial degree of the models (1-6; 3 by default).

    Raises:
        ShapeError, InvalidInputError: bad arguments.
        SetTooLargeError: the speed set reaches a speed limit (saturation is not modelled).
    """
    where = "reach_bicycle_taylor"
    if not isinstance(initial, Zonotope):
        raise InvalidInputError(f"{where}: expected initial a Zonotope or Interval, got {type(initial).__name__}")
    if initial.dim != 4:
        raise ShapeError(
            f"{where}: expected a 4-D initial set over (x, y, heading, speed), got dimension {initial.dim}"
        )
    n_periods = check_positive_int(periods, where=where, name="periods")
    dt = check_positive_float(policy_period_s, where=where, name="policy_period_s") / check_positive_int(
        substeps, where=where, name="substeps"
    )
    p = params if params is not None else BicycleParams.highway_env()
    if not isinstance(p, BicycleParams):
        raise InvalidInputError(f"{where}: expected params a BicycleParams, got {type(p).__name__}")
    if isinstance(inputs, Zonotope):
        seq = [inputs] * n_periods
    elif isinstance(inputs, Sequence) and not isinstance(inputs, (str, bytes)):
        seq = list(inputs)
        if len(seq) != n_periods:
            raise ShapeError(f"{where}: expected {n_periods} input sets (one per period), got {len(seq)}")
    else:
        raise InvalidInputError(
            f"{where}: expected inputs an Interval or a sequence of Intervals, got {type(inputs).__name__}"
        )
    boxes = []
    for k, u in enumerate(seq):
        if not isinstance(u, Interval):
            raise InvalidInputError(f"{where}: expected input {k} an Interval (box), got {type(u).__name__}")
        if u.dim != 2:
            raise ShapeError(f"{where}: expected input {k} over (accel, steering), got dimension {u.dim}")
        boxes.append((float(u.lower[0]), float(u.upper[0]), *_beta_interval(float(u.lower[1]), float(u.upper[1]), p)))
    if not (isinstance(degree, (int, np.integer)) and 1 <= int(degree) <= 6):
        raise InvalidInputError(f"{where}: expected degree an int in [1, 6], got {degree!r}")
    G = initial.generators
    G = G[:, np.any(G != 0.0, axis=0)]
    n0 = G.shape[1]
    nf = n0 + 2 * n_periods
    b = basis(nf, int(degree))
    state = [TaylorModel.affine(b, float(initial.center[r]), {v: float(G[r, v]) for v in range(n0)}) for r in range(4)]
    sets = [TaylorModelSet(state)]
    half_l = p.length_m / 2.0
    step = 0
    for k, (a0, a1, b0, b1) in enumerate(boxes):
        fa, fb = n0 + 2 * k, n0 + 2 * k + 1
        acc = TaylorModel.affine(b, (a0 + a1) / 2.0, {fa: (a1 - a0) / 2.0})
        beta = TaylorModel.affine(b, (b0 + b1) / 2.0, {fb: (b1 - b0) / 2.0})
        sin_b = beta.sin()
        for _ in range(substeps):
            x, y, psi, v = state
            vlo, vhi = v.bound()
            if vlo < p.min_speed_mps or vhi > p.max_speed_mps:
                raise SetTooLargeError(
                    f"{where}: the speed set [{vlo:.3f}, {vhi:.3f}] m/s at sub-step {step} leaves the unsaturated "
                    "range "
                    f"[{p.min_speed_mps}, {p.max_speed_mps}] m/s; the Taylor-model method does not model the "
                    "saturation "
                    f"(use reach_bicycle)"
                )
            sin_th, cos_th = (psi + beta).sin_cos()
            x = x + (v * cos_th).scale(dt)
            y = y + (v * sin_th).scale(dt)
            psi = psi + (v * sin_b).scale(dt / half_l)
            v = v + acc.scale(dt)
            state = [x, y, psi, v]
            sets.append(TaylorModelSet(state))
            step += 1
    times = np.arange(len(sets)) * dt
    return TaylorFlowpipe(step_sets=sets, times_s=times, factors=nf, degree=int(degree),
                          policy_period_s=float(policy_period_s), substeps=int(substeps), params=p,
                          initial_center=np.array(initial.center), initial_generators=G, input_boxes=boxes)

