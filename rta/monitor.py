"""The runtime monitor: every Δt it decides who drives, with sets that justify the decision.

The infinite-horizon conditions of Definition 1 are made finite with a *certified backup*
maneuver ``BK`` (:class:`BrakeInLane`): full braking while keeping the lane, ending with one
period whose deceleration brings the speed exactly to zero, then standing still. Under the
assumptions (other vehicles never reverse and keep their lane bands; vehicles behind are
responsible for their distance), a stopped ego in phi_safe stays in phi_safe, so
``R(s, BK, ∞) ⊆ phi_safe`` holds when the reachable sets of ``BK`` from ``s`` stay in phi_safe
until the speed set is ``{0}`` — a bounded horizon.

For a state ``s`` and a first command ``u`` the monitor computes
``R(R(s, u, Δt), BK, ∞)`` (one period of ``u`` from the measured-state set, then ``BK``, a
closed-loop reachable set whose steering shares generators with the state set) and checks it
against phi_safe: call this *u is recoverable at s*.

* In AC mode: the AC is kept iff its proposal is not a fault, ``R(s_t, AC, kΔt) ⊆ phi_safe``
  (first period the proposed command, later periods its ``command_set``: Eq. (1)), and the
  proposal is recoverable (Definition 1 (1), (3)). Otherwise AC -> BC (Eq. (1)).
* In BC mode: ``s_t ∈ phi_rec`` iff the AC's proposal passes the AC checks and
  ``R(s_t, BK, ∞) ⊆ phi_safe`` (Definition 1 (2)); then BC -> AC. Otherwise the BC drives:
  ORCA-Drive's command if it is recoverable, else the backup's own command.

Every applied command is recoverable or is the backup's (which was certified by the previous
decision), so ``R(s_t, BK, ∞) ⊆ phi_safe`` is an invariant of the closed loop: Theorem 1's
condition (3) for the composite BC (ORCA-Drive guarded by BK).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from reach import BicycleParams, CorrelatedInputSet, Flowpipe, Interval, Zonotope, reach_bicycle
from reach.errors import InvalidInputError
from rta.controllers.base import ActuatorLimits
from rta.mode_manager import Mode, Verdicts, next_mode
from rta.spec import Assumptions, SafetySpec, Verdict, premises
from rta.spec.prediction import predict_others
from rta.world import WorldSet, WorldState

__all__ = ["BrakeInLane", "RuntimeMonitor", "Decision"]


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
    period_s: float = 0.5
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


@dataclass
class Decision:
    """One decision of the monitor.

    Attributes:
        mode: the mode for the coming period.
        command: (accel_mps2, steering_rad) applied.
        source: "ac", "orca-drive" or "backup".
        reason: which check passed or failed, on which vehicle and sub-step.
        verdicts: the mode manager's inputs.
        ac_proposal: what the AC proposed (None if it faulted before answering).
        ac_fault: the fault description, if any.
        flowpipes: the reachable sets behind the decision ("ac_horizon", "ac_recovery",
            "bc_recovery", "backup_from_state").
        checks: the spec verdicts by name.
        decision_ms: wall time of the decision.
        world: the world state decided on (for replay).
        assumption_violations: the other vehicles' observed states that the model did not
            predict at the previous decision (:mod:`rta.spec.premises`): while any is
            reported, the run is outside the guarantee.
    """

    mode: Mode
    command: tuple[float, float]
    source: str
    reason: str
    verdicts: Verdicts
    ac_proposal: tuple[float, float] | None
    ac_fault: str | None
    flowpipes: dict[str, Flowpipe] = field(default_factory=dict, repr=False)
    checks: dict[str, Verdict] = field(default_factory=dict, repr=False)
    decision_ms: float = 0.0
    world: WorldState | None = field(default=None, repr=False)
    assumption_violations: tuple[premises.PremiseViolation, ...] = ()


class RuntimeMonitor:
    """The Simplex-Drive monitor (see the module docstring).

    Args:
        advanced: the AC (``command(world)``, ``command_set(world_set)``).
        baseline: the BC's proposer (ORCA-Drive).
        spec, assumptions: phi_safe and the model of the other vehicles.
        horizon_periods: k of Eq. (1).
        ac_time_budget_s: an AC answer later than this is a fault.
        params: the ego's bicycle (Table II actuators, speed range [0, 20] m/s).
    """

    def __init__(
        self,
        advanced: Any,
        baseline: Any,
        spec: SafetySpec | None = None,
        assumptions: Assumptions | None = None,
        horizon_periods: int = 4,
        *,
        ac_time_budget_s: float = 0.1,
        params: BicycleParams | None = None,
        backup: BrakeInLane | None = None,
    ) -> None:
        if isinstance(horizon_periods, bool) or not isinstance(horizon_periods, int) or horizon_periods < 1:
            raise InvalidInputError(f"RuntimeMonitor: expected horizon_periods an int >= 1, got {horizon_periods!r}")
        self.advanced = advanced
        self.baseline = baseline
        self.spec = spec or SafetySpec()
        self.assumptions = assumptions or Assumptions()
        self.k = horizon_periods
        self.ac_time_budget_s = ac_time_budget_s
        self.params = params or BicycleParams.table2(min_speed_mps=0.0, max_speed_mps=20.0)
        self.backup = backup or BrakeInLane()
        self.limits = ActuatorLimits(steering_max_rad=self.params.steering_max_rad)
        self.mode = Mode.BC
        self.history: list[Decision] = []
        self._certified = False  # R(s_t, BK, ∞) ⊆ phi_safe established by the last decision
        self._expected: premises.Expectation | None = None
        self._cache: dict[Any, Any] = {}

    def check_initial(self, world: WorldState) -> tuple[Verdict, tuple[premises.PremiseViolation, ...]]:
        """Theorem 1's condition (1) for a start (``SafetySpec.initial_state_ok``) and the
        premises the start itself violates (:func:`rta.spec.premises.check_start`). Never raises
        on a valid world state; a start outside phi_safe or the premises is reported."""
        if not isinstance(world, WorldState):
            raise InvalidInputError(f"RuntimeMonitor.check_initial: expected a WorldState, got {type(world).__name__}")
        return self.spec.initial_state_ok(world), premises.check_start(world)

    def reset(self) -> None:
        self.mode = Mode.BC
        self.history = []
        self._certified = False
        self._expected = None
        if hasattr(self.baseline, "reset"):
            self.baseline.reset()
        if hasattr(self.advanced, "reset"):
            self.advanced.reset()

    # ------------------------------------------------------------------ sets
    def world_set(self, world: WorldState) -> WorldSet:
        A = self.assumptions
        return WorldSet.around(world, position_m=A.position_error_m, heading_rad=A.heading_error_rad, speed_mps=A.speed_error_mps)

    def _stop_periods(self, v_max: float) -> int:
        return int(math.ceil(max(v_max, 0.0) / (self.backup.brake_mps2 * self.backup.period_s) + 1e-9)) + 1

    def recovery_flowpipe(self, ws: WorldSet, first: tuple[float, float] | None) -> Flowpipe:
        """``R(R(s, first, Δt), BK, ∞)`` as a finite flowpipe (``first=None``: BK from s),
        ending when the backup has stopped the ego."""
        S0 = ws.ego_set
        v_max = float(S0.upper[3]) + (max(first[0], 0.0) * self.backup.period_s if first else 0.0)
        n = self._stop_periods(v_max) + (1 if first else 0)
        counter = {"k": 0}

        def inputs(S: Zonotope) -> Any:
            k = counter["k"]
            counter["k"] += 1
            if first is not None and k == 0:
                return Interval([first[0], first[1]], [first[0], first[1]])
            return self.backup.input_set(S)

        return reach_bicycle(S0, inputs, n, params=self.params, order=6.0)

    def _stopped(self, fp: Flowpipe) -> bool:
        h = fp.final_set.interval_hull()
        return float(h.upper[3]) <= 1e-3 and float(h.lower[3]) >= -1e-3

    def recoverable(self, ws: WorldSet, first: tuple[float, float] | None) -> tuple[bool, Verdict, Flowpipe]:
        fp = self.recovery_flowpipe(ws, first)
        v = self.spec.check(fp, ws, self.assumptions, cache=self._cache)
        if v.ok and not self._stopped(fp):
            return False, Verdict(False, None, v.checked_vehicles), fp
        return v.ok, v, fp

    def ac_horizon_flowpipe(self, ws: WorldSet, proposal: tuple[float, float]) -> Flowpipe:
        """``R(s, AC, kΔt)``: the proposal for the first period, then the AC's command_set."""
        S0 = ws.ego_set
        counter = {"k": 0}

        def inputs(S: Zonotope) -> Any:
            k = counter["k"]
            counter["k"] += 1
            if k == 0:
                return Interval([proposal[0], proposal[1]], [proposal[0], proposal[1]])
            h = S.interval_hull()
            ego_box = Interval(h.lower, h.upper)
            if getattr(self.advanced, "command_set_ignores_world", False):
                others = ws.other_sets  # its bound does not read the world (declared)
            else:
                others = self.predicted_other_sets(ws, k * self.backup.period_s)
            return self.advanced.command_set(WorldSet(ws.nominal, ego_box, others))

        return reach_bicycle(S0, inputs, self.k, params=self.params)

    def predicted_other_sets(self, ws: WorldSet, t_s: float) -> tuple[Interval, ...]:
        """Boxes over (x, y, heading, speed) containing every other vehicle's state at time
        ``t_s`` under the assumptions (centre from ``reach.other_vehicle_reach_bounds``, heading
        within the assumption's bound, speed within the acceleration and speed bounds).
        An AC whose ``command_set`` does not read the world declares
        ``command_set_ignores_world = True`` and is spared this computation."""
        A = self.assumptions
        # lanes the ego may overlap unseen before t_s (a superset of SafetySpec.blind_lanes
        # over the horizon): every lane within one lane width of its footprint now
        e = ws.ego_set.interval_hull()
        half = 0.5 * math.hypot(ws.nominal.ego.length_m, ws.nominal.ego.width_m) + self.spec.lane_width_m
        blind = frozenset(self.spec.lanes_covered(float(e.lower[1]) - half, float(e.upper[1]) + half))
        pred = predict_others(ws, self.spec, A, np.array([t_s]), blind_lanes=blind)
        out = []
        for i, o in enumerate(ws.nominal.others):
            b = pred.bounds[i]
            h = (abs(o.heading_rad) if o.crashed else max(b.heading_max_rad, abs(o.heading_rad))) + A.heading_error_rad
            out.append(Interval([pred.centre_lo[i, 0, 0], pred.centre_lo[i, 0, 1], -h, pred.speed_lo[i, 0]],
                                [pred.centre_hi[i, 0, 0], pred.centre_hi[i, 0, 1], h, pred.speed_hi[i, 0]]))
        return tuple(out)

    # ------------------------------------------------------------------ the AC
    def propose(self, world: WorldState) -> tuple[tuple[float, float] | None, str | None]:
        """The AC's proposal, or a fault description (never raises)."""
        t0 = time.perf_counter()
        try:
            out = self.advanced.command(world)
        except Exception as exc:  # a faulty AC is a verdict, not a crash
            return None, f"AC raised {type(exc).__name__}: {exc}"
        dt = time.perf_counter() - t0
        try:
            a, s = float(out[0]), float(out[1])
        except Exception:
            return None, f"AC returned {out!r}, expected (accel_mps2, steering_rad)"
        if not (math.isfinite(a) and math.isfinite(s)):
            return (a, s), f"AC returned a non-finite command ({a}, {s})"
        if not self.limits.contains(a, s):
            return (a, s), f"AC command ({a:.3f}, {s:.3f}) outside the actuator box"
        if dt > self.ac_time_budget_s:
            return (a, s), f"AC answered late ({1e3 * dt:.1f} ms > {1e3 * self.ac_time_budget_s:.1f} ms)"
        return (a, s), None

    def _backup_certified_now(self, ws: WorldSet, flowpipes: dict[str, Flowpipe], checks: dict[str, Verdict]) -> bool:
        if "backup_from_state" in checks:
            return checks["backup_from_state"].ok
        ok_b, vb, fp_b = self.recoverable(ws, None)
        flowpipes["backup_from_state"] = fp_b
        checks["backup_from_state"] = vb
        return ok_b

    def _check_ac_horizon(self, ws: WorldSet, proposal: tuple[float, float], flowpipes: dict[str, Flowpipe],
                          checks: dict[str, Verdict]) -> tuple[bool, str, str | None]:
        """Eq. (1)'s ``R(s, AC, kΔt) ⊆ phi_safe`` and Definition 1 (3) for the proposal:
        ``(ok, reason, fault)``, ``fault`` set when the AC's ``command_set`` failed."""
        try:
            fp_h = self.ac_horizon_flowpipe(ws, proposal)
        except Exception as exc:  # the AC's command_set failed: a fault of the AC
            msg = f"AC command_set failed: {type(exc).__name__}: {exc}"
            return False, msg, msg
        flowpipes["ac_horizon"] = fp_h
        vh = self.spec.check(fp_h, ws, self.assumptions, cache=self._cache)
        checks["ac_horizon"] = vh
        if not vh.ok:
            return False, f"R(s, AC, {self.k}Δt) leaves phi_safe: {vh.describe()}", None
        ok_r, vr, fp_r = self.recoverable(ws, proposal)
        flowpipes["ac_recovery"] = fp_r
        checks["ac_recovery"] = vr
        return ok_r, self._recovery_reason(ok_r, vr), None

    def _check_ac_one_period(self, ws: WorldSet, proposal: tuple[float, float], flowpipes: dict[str, Flowpipe],
                             checks: dict[str, Verdict]) -> tuple[bool, str]:
        """The same two checks for k = 1 from one flowpipe: ``R(s, AC, Δt)`` is the first
        period of ``R(R(s, AC, Δt), BK, ∞)`` (same initial set, same first command), and
        :meth:`SafetySpec.check` returns the earliest violation, so the horizon check fails
        iff the recovery check's violation lies in the first period."""
        ok_r, vr, fp_r = self.recoverable(ws, proposal)
        m = fp_r.substeps
        fp_h = Flowpipe(step_sets=fp_r.step_sets[: m + 1], times_s=fp_r.times_s[: m + 1], policy_period_s=fp_r.policy_period_s,
                        substeps=m, integration=fp_r.integration, params=fp_r.params, pieces=fp_r.pieces,
                        _interval_builder=lambda: fp_r.interval_sets[:m])
        flowpipes["ac_horizon"] = fp_h
        if vr.violation is not None and vr.violation.step <= m:
            checks["ac_horizon"] = vr
            return False, f"R(s, AC, 1Δt) leaves phi_safe: {vr.describe()}"
        checks["ac_horizon"] = Verdict(True, None, vr.checked_vehicles)
        flowpipes["ac_recovery"] = fp_r
        checks["ac_recovery"] = vr
        return ok_r, self._recovery_reason(ok_r, vr)

    @staticmethod
    def _recovery_reason(ok: bool, vr: Verdict) -> str:
        if ok:
            return "AC reach safe and recoverable"
        return f"AC proposal not recoverable: {vr.describe() if vr.violation else 'backup does not stop within its horizon'}"

    def _no_reverse(self, ws: WorldSet, cmd: tuple[float, float]) -> tuple[float, float]:
        """The ego never reverses: a braking command harder than what stops it within the
        period (``a >= -v_min / Δt``, the lowest speed of its state set) is limited to the stop.
        highway-env's speed clip lets ``a < 0`` at a standstill move the ego backwards."""
        v_min = max(float(ws.ego_set.lower[3]), 0.0)
        a_floor = -v_min / self.backup.period_s
        return (max(cmd[0], a_floor), cmd[1]) if cmd[0] < a_floor else cmd

    # ------------------------------------------------------------------ the decision
    def decide(self, world: WorldState) -> Decision:
        """One decision (Eq. (1) with Definition 1's phi_rec)."""
        t0 = time.perf_counter()
        if not isinstance(world, WorldState):
            raise InvalidInputError(f"RuntimeMonitor.decide: expected a WorldState, got {type(world).__name__}")
        ws = self.world_set(world)
        self._cache = {}  # one prediction of the other vehicles per world set and horizon
        violations = premises.check(self._expected, world, self.spec)
        flowpipes: dict[str, Flowpipe] = {}
        checks: dict[str, Verdict] = {}
        proposal, fault = self.propose(world)
        raw_proposal = proposal
        ac_ok = False
        reason_ac = fault or ""
        if fault is None and proposal is not None:
            proposal = self._no_reverse(ws, proposal)  # what is checked is what is applied
            if self.k == 1:
                ac_ok, reason_ac = self._check_ac_one_period(ws, proposal, flowpipes, checks)
            else:
                ac_ok, reason_ac, fault = self._check_ac_horizon(ws, proposal, flowpipes, checks)
        in_rec = False
        if self.mode is Mode.BC and ac_ok:
            if self._certified:
                # Definition 1 (2) holds by the invariant: the previous applied command was
                # certified recoverable, and its flowpipe contains BK from this state
                in_rec = True
            else:
                ok_b, vb, fp_b = self.recoverable(ws, None)
                flowpipes["backup_from_state"] = fp_b
                checks["backup_from_state"] = vb
                in_rec = ok_b
                if not ok_b:
                    reason_ac = ("AC check passed but s not in phi_rec: R(s, BK, inf) leaves phi_safe: "
                                 + (vb.describe() if vb.violation else "backup does not stop within its horizon"))
        elif self.mode is Mode.AC:
            in_rec = ac_ok
        verdicts = Verdicts(ac_reach_safe=ac_ok, in_phi_rec=in_rec, ac_fault=fault is not None)
        mode = next_mode(self.mode, verdicts)
        if mode is Mode.AC and proposal is not None:
            cmd, source, reason = proposal, "ac", reason_ac
        else:
            try:
                bc_cmd = tuple(float(x) for x in self.baseline.command(world))
                if not (len(bc_cmd) == 2 and all(math.isfinite(x) for x in bc_cmd) and self.limits.contains(*bc_cmd)):
                    raise ValueError(f"BC returned {bc_cmd!r}")
                bc_cmd = self._no_reverse(ws, (bc_cmd[0], bc_cmd[1]))
                ok_o, vo, fp_o = self.recoverable(ws, (bc_cmd[0], bc_cmd[1]))
                flowpipes["bc_recovery"] = fp_o
                checks["bc_recovery"] = vo
            except Exception as exc:  # a BC fault is reported loudly and the backup drives
                ok_o, bc_cmd = False, (0.0, 0.0)
                reason_ac = f"BC FAULT {type(exc).__name__}: {exc}; " + reason_ac
            if ok_o:
                cmd, source = (bc_cmd[0], bc_cmd[1]), "orca-drive"
            else:
                cmd, source = self.backup.command(world), "backup"
                if "BC FAULT" not in reason_ac:
                    reason_ac = (reason_ac + "; " if reason_ac else "") + "ORCA-Drive's command not recoverable"
            reason = f"BC ({source}): " + (reason_ac or "in BC, s not in phi_rec")
        # the invariant for the next decision: the applied command is certified recoverable,
        # or it is BK's own command from a state that was certified
        if source == "ac":
            self._certified = True
        elif source == "orca-drive":
            self._certified = True
        else:
            self._certified = self._certified or self._backup_certified_now(ws, flowpipes, checks)
        self.mode = mode
        self._expected = premises.expect(ws, self.spec, self.assumptions, self.backup.period_s,
                                         substeps=5, cache=self._cache)  # reach_bicycle's sub-steps
        self._cache = {}
        dec = Decision(mode=mode, command=(float(cmd[0]), float(cmd[1])), source=source, reason=reason,
                       verdicts=verdicts, ac_proposal=raw_proposal, ac_fault=fault, flowpipes=flowpipes, checks=checks,
                       decision_ms=1e3 * (time.perf_counter() - t0), world=world, assumption_violations=violations)
        self.history.append(dec)
        return dec
