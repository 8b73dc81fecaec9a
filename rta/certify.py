"""Certification, apart from the monitor: the reachable sets and checks every decision, proof
obligation, trace check and scenario start rests on.

A :class:`Certifier` is a frozen value — the spec (phi_safe), the model of the other vehicles,
the ego's bicycle, the certified backup ``BK`` and the plant's sub-steps — with no episode
state. For a measured world set ``ws`` and a first command ``u`` it computes
``R(R(s, u, Δt), BK, ∞)`` (:meth:`Certifier.recovery_flowpipe`; ``u = None``: the backup from
``s``) and whether it stays in phi_safe (:meth:`Certifier.recoverable`: *u is recoverable at
s*), the AC's horizon ``R(s, AC, kΔt)`` (:meth:`Certifier.ac_horizon_flowpipe`: the
proposal, then the AC's ``command_set`` over the ego's box and the others' predicted boxes,
:meth:`Certifier.predicted_other_sets`), and the largest recoverable acceleration along a
steering (:meth:`Certifier.largest_recoverable`, the filter's bisection).
:class:`rta.monitor.RuntimeMonitor` decides with one; ``proofs/`` and :mod:`rta.trace` check
with one of the same configuration.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from functools import cached_property
from typing import Any

import numpy as np

from reach import BicycleParams, Flowpipe, Interval, Zonotope, reach_bicycle
from reach.errors import InvalidInputError
from reach.solve import kernels as _kernels
from rta.backup import BrakeInLane
from rta.constants import SUBSTEPS_PER_PERIOD
from rta.controllers.base import ActuatorLimits
from rta.spec import Assumptions, SafetySpec, Verdict
from rta.spec.prediction import PredictionContext, predict_others
from rta.world import WorldSet, WorldState

__all__ = ["Certifier", "RECOVERY_ORDER"]

#: the zonotope order the recovery flowpipes are reduced to (the backup's closed loop)
RECOVERY_ORDER = 6.0


def _table2_params() -> BicycleParams:
    return BicycleParams.table2(min_speed_mps=0.0, max_speed_mps=20.0)


@dataclass(frozen=True)
class Certifier:
    """The stateless certification of one configuration (see the module docstring).

    Attributes:
        spec, assumptions: phi_safe and the model of the other vehicles.
        params: the ego's bicycle (Table II actuators, speed range [0, 20] m/s).
        backup: the certified backup ``BK``; its ``period_s`` is the policy period Δt.
        substeps: the plant's simulation sub-steps per period (every reach call and the
            prediction grid use them).
        order: the zonotope order of the recovery flowpipes.
    """

    spec: SafetySpec = field(default_factory=SafetySpec)
    assumptions: Assumptions = field(default_factory=Assumptions)
    params: BicycleParams = field(default_factory=_table2_params)
    backup: BrakeInLane = field(default_factory=BrakeInLane)
    substeps: int = SUBSTEPS_PER_PERIOD
    order: float = RECOVERY_ORDER

    def __post_init__(self) -> None:
        if isinstance(self.substeps, bool) or not isinstance(self.substeps, int) or self.substeps < 1:
            raise InvalidInputError(f"Certifier: expected substeps an int >= 1, got {self.substeps!r}")
        bp = self.backup.period_s
        if isinstance(bp, bool) or not isinstance(bp, (int, float)) or not 0.0 < bp < math.inf:
            raise InvalidInputError(f"Certifier: expected the backup's period_s a finite number > 0, got {bp!r}")
        # the compiled reach kernels (reach.solve.kernels) compile, or load from numba's cache,
        # here: once per process, never inside a decision (SIMPLEX_DRIVE_COMPILED=0: the reference)
        _kernels.ensure_compiled()

    @property
    def period_s(self) -> float:
        """The policy period Δt (the backup's)."""
        return float(self.backup.period_s)

    @cached_property
    def limits(self) -> ActuatorLimits:
        p = self.params
        return ActuatorLimits(p.accel_min_mps2, p.accel_max_mps2, p.steering_max_rad)

    # ------------------------------------------------------------------ the world
    def world_set(self, world: WorldState) -> WorldSet:
        """The measured world with the model's measurement errors."""
        A = self.assumptions
        return WorldSet.around(
            world, position_m=A.position_error_m, heading_rad=A.heading_error_rad, speed_mps=A.speed_error_mps
        )

    def context(self, ws: WorldSet) -> PredictionContext:
        """A fresh prediction context for one decision at ``ws``."""
        return PredictionContext(ws, self.spec.road, self.assumptions)

    def check_initial(self, world: WorldState) -> Verdict:
        """Theorem 1's condition (1) for a start (:meth:`SafetySpec.initial_state_ok`)."""
        return self.spec.initial_state_ok(world)

    # ------------------------------------------------------------------ the backup
    def stop_periods(self, v_max: float) -> int:
        """Periods of the backup that stop the ego from ``v_max``, plus one (the last stands)."""
        return int(math.ceil(max(v_max, 0.0) / (self.backup.brake_mps2 * self.period_s) + 1e-9)) + 1

    def stopped(self, fp: Flowpipe) -> bool:
        """Whether the flowpipe ends with the ego standing (its speed set ``{0}``)."""
        h = fp.final_set.interval_hull()
        return float(h.upper[3]) <= 1e-3 and float(h.lower[3]) >= -1e-3

    def recovery_flowpipe_from(self, S0: Zonotope, first: tuple[float, float] | Interval | None) -> Flowpipe:
        """``R(R(S0, first, Δt), BK, ∞)`` as a finite flowpipe, ending when the backup has
        stopped the ego: ``first`` a command, a set of commands (an :class:`Interval`), or
        ``None`` (the backup from ``S0``)."""
        if first is None:
            a_hi = 0.0
        elif isinstance(first, Interval):
            a_hi = max(float(first.upper[0]), 0.0)
        else:
            a_hi = max(first[0], 0.0)
        v_max = float(S0.upper[3]) + a_hi * self.period_s
        n = self.stop_periods(v_max) + (0 if first is None else 1)
        U0 = first if first is None or isinstance(first, Interval) else Interval([first[0], first[1]],
                                                                                  [first[0], first[1]])

        law = getattr(self.backup, "law", None)
        if law is not None:
            inputs: Any = law(U0)  # a reach.solve.laws schedule: the reach runs it compiled
        else:

            def inputs(period: int, S: Zonotope) -> Any:
                if U0 is not None and period == 0:
                    return U0
                return self.backup.input_set(S)

        return reach_bicycle(S0, inputs, n, policy_period_s=self.period_s, substeps=self.substeps, params=self.params,
                             order=self.order)

    def recovery_flowpipe(self, ws: WorldSet, first: tuple[float, float] | None) -> Flowpipe:
        """``R(R(s, first, Δt), BK, ∞)`` from the measured world set (``first=None``: BK from s)."""
        return self.recovery_flowpipe_from(ws.ego_set, first)

    def recoverable(self, ws: WorldSet, first: tuple[float, float] | None, *,
                    context: PredictionContext | None = None) -> tuple[bool, Verdict, Flowpipe]:
        """Whether ``first`` (``None``: the backup from now) is recoverable at ``ws``:
        ``R(R(s, first, Δt), BK, ∞) ⊆ phi_safe`` with the backup standing at its end."""
        fp = self.recovery_flowpipe(ws, first)
        stopped = self.stopped(fp)
        v = self.spec.check(fp, ws, self.assumptions, context=context, standing_tail=stopped)
        if v.ok and not stopped:
            return False, Verdict(False, None, v.checked_vehicles), fp
        return v.ok, v, fp

    def no_reverse(self, ws: WorldSet, cmd: tuple[float, float]) -> tuple[float, float]:
        """The ego never reverses: a braking command harder than what stops it within the
        period (``a >= -v_min / Δt``, the lowest speed of its state set) is limited to the stop.
        highway-env's speed clip lets ``a < 0`` at a standstill move the ego backwards."""
        v_min = max(float(ws.ego_set.lower[3]), 0.0)
        a_floor = -v_min / self.backup.period_s
        return (max(cmd[0], a_floor), cmd[1]) if cmd[0] < a_floor else cmd

    def largest_recoverable(self, ws: WorldSet, proposal: tuple[float, float], iterations: int, *,
                            context: PredictionContext | None = None
                            ) -> tuple[tuple[float, float], Flowpipe, Verdict] | None:
        """The proposal's steering with the largest acceleration in ``[a_floor, a]`` whose command
        is recoverable (bisection, ``iterations`` steps), with its flowpipe and verdict;
        ``None`` when even the lowest (full braking, limited to a stop) is not."""
        a_prop, steer = proposal
        lo = self.no_reverse(ws, (self.params.accel_min_mps2, steer))[0]
        if lo >= a_prop:
            return None
        ok, v, fp = self.recoverable(ws, (lo, steer), context=context)
        if not ok:
            return None
        best, best_fp, best_v, hi = lo, fp, v, a_prop
        for _ in range(iterations):
            mid = 0.5 * (best + hi)
            ok, v, fp = self.recoverable(ws, (mid, steer), context=context)
            if ok:
                best, best_fp, best_v = mid, fp, v
            else:
                hi = mid
        return (best, steer), best_fp, best_v

    # ------------------------------------------------------------------ the AC
    def ac_inputs(self, ws: WorldSet, ac: Any, *, first: tuple[float, float] | None = None,
                  backup_after: int | None = None, context: PredictionContext | None = None
                  ) -> Callable[[int, Zonotope], Any]:
        """The AC's input law over a flowpipe from ``ws``: period 0 ``first`` (the proposal)
        when given, else the AC's bound at the measured world; a later period the AC's bound
        (``input_set`` when it shares the state set's generators, else ``command_set``) over the
        ego's reachable box and the others' predicted boxes at that time (the measured boxes
        for an AC that declares ``command_set_ignores_world``); from period ``backup_after`` on
        the backup's."""
        ignores = bool(getattr(ac, "command_set_ignores_world", False))

        def inputs(period: int, S: Zonotope) -> Any:
            if backup_after is not None and period >= backup_after:
                return self.backup.input_set(S)
            if period == 0 and first is not None:
                return Interval([first[0], first[1]], [first[0], first[1]])
            h = S.interval_hull()
            others = ws.other_sets if ignores or period == 0 else \
                self.predicted_other_sets(ws, period * self.period_s, context=context)
            wsk = WorldSet(ws.nominal, Interval(h.lower, h.upper), others)
            return ac.input_set(S, wsk) if hasattr(ac, "input_set") else ac.command_set(wsk)

        return inputs

    def ac_horizon_flowpipe(self, ws: WorldSet, ac: Any, proposal: tuple[float, float], k: int, *,
                            context: PredictionContext | None = None) -> Flowpipe:
        """``R(s, AC, kΔt)``: the proposal for the first period, then the AC's bound."""
        return reach_bicycle(ws.ego_set, self.ac_inputs(ws, ac, first=proposal, context=context), k,
                             policy_period_s=self.period_s, substeps=self.substeps, params=self.params)

    def ac_certificate_flowpipe(self, ws: WorldSet, ac: Any, k: int) -> Flowpipe:
        """``R(R(ws, AC, kΔt), BK, ∞)``: the AC's bound for ``k`` periods from the whole set
        (no proposal), then the backup until it stands (PO4's set)."""
        v_max = float(ws.ego_set.upper[3]) + max(self.params.accel_max_mps2, 0.0) * k * self.period_s
        return reach_bicycle(ws.ego_set, self.ac_inputs(ws, ac, backup_after=k), k + self.stop_periods(v_max),
                             policy_period_s=self.period_s, substeps=self.substeps, params=self.params,
                             order=self.order)

    def predicted_other_sets(self, ws: WorldSet, t_s: float, *,
                             context: PredictionContext | None = None) -> tuple[Interval, ...]:
        """Boxes over (x, y, heading, speed) containing every other vehicle's state at time
        ``t_s`` under the assumptions (centre from ``reach.other_vehicle_reach_bounds``, heading
        within the assumption's bound, speed within the acceleration and speed bounds), from
        the prediction on the sub-step grid (``period_s / substeps``) over ``[0, t_s]`` (the
        chain bound's "lowest so far" needs the times before ``t_s``), shared through
        ``context`` by every period of a decision."""
        A = self.assumptions
        # lanes the ego may overlap unseen before t_s (a superset of SafetySpec.blind_lanes
        # over the horizon): every lane within one lane width of its footprint now
        e = ws.ego_set.interval_hull()
        half = 0.5 * math.hypot(ws.nominal.ego.length_m, ws.nominal.ego.width_m) + self.spec.lane_width_m
        blind = frozenset(self.spec.lanes_covered(float(e.lower[1]) - half, float(e.upper[1]) + half))
        dt = self.period_s / self.substeps
        n = max(int(math.ceil(t_s / dt - 1e-9)), 1)
        times = np.linspace(0.0, n * dt, n + 1)
        times[-1] = t_s
        if abs(n * dt - t_s) > 1e-9:  # off the grid: its own prediction (the same bound, uncached)
            pred = predict_others(ws, self.spec.road, A, times, blind_lanes=blind)
        else:
            pred = self.spec.predict(ws, A, times, blind, np.ones(len(ws.nominal.others), dtype=bool), context)
        out = []
        for i, o in enumerate(ws.nominal.others):
            b = pred.bounds[i]
            h = (abs(o.heading_rad) if o.crashed else max(b.heading_max_rad, abs(o.heading_rad))) + A.heading_error_rad
            out.append(Interval([pred.centre_lo[i, -1, 0], pred.centre_lo[i, -1, 1], -h, pred.speed_lo[i, -1]],
                                [pred.centre_hi[i, -1, 0], pred.centre_hi[i, -1, 1], h, pred.speed_hi[i, -1]]))
        return tuple(out)

    # ------------------------------------------------------------------ the certificate's horizon
    @property
    def certificate_horizon_s(self) -> float:
        """How long after a decision its prediction of the others is kept for the premise check:
        the prediction grid, or the longest recovery flowpipe (one period of the first command
        at full throttle, then the backup from the ego's top speed, plus one period) when that
        is longer."""
        dt = self.period_s / self.substeps
        v_top = float(self.params.max_speed_mps) + max(float(self.params.accel_max_mps2), 0.0) * self.period_s
        longest = (self.stop_periods(v_top) + 2) * self.period_s
        return max(SafetySpec._CACHE_SUBSTEPS * dt, math.ceil(longest / dt - 1e-9) * dt)
