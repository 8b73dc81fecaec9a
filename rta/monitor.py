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
condition (3) for the composite BC (ORCA-Drive guarded by BK). A certificate rests on the
prediction of the others made when it was made: every later observation is checked against
that prediction at the time elapsed (:meth:`RuntimeMonitor.observe`), and every later
decision's prediction is nested in it (:class:`rta.spec.premises.Prior`), so that what is
certified at one decision stays certified at the next whenever the premises held — and is
reported whenever they did not.
"""

from __future__ import annotations

import dataclasses
import math
import time
from typing import Any

from reach import BicycleParams, Flowpipe, Interval
from reach.errors import GuaranteeVoidError, InvalidInputError
from rta.backup import BrakeInLane
from rta.certify import Certifier
from rta.constants import ACCEL_MAX_MPS2, SUBSTEPS_PER_PERIOD
from rta.decision import Decision, DecisionPass, Evidence, Proposal
from rta.mode_manager import Mode, Source, Verdicts, mode_of, next_mode, next_source
from rta.premise_watch import PremiseWatch
from rta.progress import ProgressRule
from rta.spec import Assumptions, SafetySpec, Verdict, premises
from rta.spec.prediction import PredictionContext
from rta.world import WorldSet, WorldState

__all__ = ["BrakeInLane", "RuntimeMonitor", "Decision", "Proposal", "Evidence", "INTERVENTIONS"]

#: How the monitor intervenes when the AC's proposal is not certified: ``"switch"`` (the
#: paper's Simplex: the BC drives until s is in phi_rec again) or ``"filter"`` (the
#: recoverable command closest to the proposal: its steering with the largest accepted
#: acceleration, then ORCA-Drive's command, then the backup).
INTERVENTIONS = ("switch", "filter")


class RuntimeMonitor:
    """The Simplex-Drive monitor (see the module docstring).

    Args:
        advanced: the AC (``command(world)``, ``command_set(world_set)``).
        baseline: the BC's proposer (ORCA-Drive).
        spec, assumptions: phi_safe and the model of the other vehicles.
        horizon_periods: k of Eq. (1).
        ac_time_budget_s: an AC answer later than this is a fault.
        params: the ego's bicycle (Table II actuators, speed range [0, 20] m/s).
        backup: the certified backup ``BK``.
        intervention: ``"switch"`` (the paper's Simplex, default) or ``"filter"``
            (:data:`INTERVENTIONS`).
        progress_periods: the progress rule (liveness): after this many consecutive periods
            in which the ego was slower than ``stall_speed_mps`` without gaining 0.5 m/s² on
            average (whoever drove), at a decision that would apply the AC's command, the BC drives —
            ORCA-Drive's command when it is recoverable and moves the ego, else a creep toward
            an adjacent lane's centre (the target lane's side first; ``creep_accel_mps2`` at
            most, the largest recoverable acceleration by bisection) — until the ego is faster
            than ``resume_speed_mps``. ``None`` turns the rule off.
        creep_accel_mps2: the creep's largest acceleration (0 turns the creep off).
        block_lookahead_m: the progress rule also hands over at once while a standing or crashed
            vehicle stands in the ego's lane within this distance ahead and ORCA-Drive plans
            another lane (0 turns this trigger off).
        bc_filter: the composite BC's guard filters too: when ORCA-Drive's command is not
            recoverable, its steering with the largest recoverable acceleration (source
            ``orca-filtered``) before the backup's full braking. Off by default (the guard is
            the backup alone): measured on density 1.5, seed 0, 120 decisions, it cut the
            backup's decisions from 34 to 5 but not the speed (12.12 -> 11.79 m/s).
        substeps: the plant's simulation sub-steps per policy period (highway-env's
            ``simulation_frequency // policy_frequency``; Table II: 10 Hz / 2 Hz = 5): every reach
            call, the other vehicles' prediction grid and the premise expectation use them.
        period_s: the policy period Δt (default: ``backup.period_s``, Table II's 0.5 s; given
            without ``backup``, the default backup with this period; given with one, it must
            equal the backup's).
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
        intervention: str = "switch",
        progress_periods: int | None = 2,
        stall_speed_mps: float = 10.0,
        resume_speed_mps: float = 12.0,
        filter_iterations: int = 4,
        bc_filter: bool = False,
        creep_accel_mps2: float = 1.0,
        block_lookahead_m: float = 60.0,
        substeps: int = SUBSTEPS_PER_PERIOD,
        period_s: float | None = None,
        flood_reports: int = 20,
        flood_window: int = 10,
        on_flood: str = "report",
        nest_predictions: bool = True,
    ) -> None:
        for name, val in (("flood_reports", flood_reports), ("flood_window", flood_window)):
            if isinstance(val, bool) or not isinstance(val, int) or val < 1:
                raise InvalidInputError(f"RuntimeMonitor: expected {name} an int >= 1, got {val!r}")
        if on_flood not in ("report", "raise"):
            raise InvalidInputError(f"RuntimeMonitor: expected on_flood 'report' or 'raise', got {on_flood!r}")
        #: the guarantee is void (``Decision.guarantee``; with ``on_flood="raise"`` a
        #: GuaranteeVoidError) while the premise check reported more than ``flood_reports``
        #: violations over the last ``flood_window`` decisions: the model is plainly wrong here
        self.flood_reports, self.flood_window, self.on_flood = flood_reports, flood_window, on_flood
        #: each decision's prediction of the others is intersected with the certificate in force
        #: where its premises held (premises.Prior): the induction step's nesting
        self.nest_predictions = bool(nest_predictions)
        if isinstance(substeps, bool) or not isinstance(substeps, int) or substeps < 1:
            raise InvalidInputError(f"RuntimeMonitor: expected substeps an int >= 1, got {substeps!r}")
        if period_s is not None and (isinstance(period_s, bool) or not isinstance(period_s, (int, float))
                                     or not 0.0 < period_s < math.inf):
            raise InvalidInputError(f"RuntimeMonitor: expected period_s a finite number > 0, got {period_s!r}")
        if backup is not None and period_s is not None and abs(float(backup.period_s) - float(period_s)) > 1e-12:
            raise InvalidInputError(
                f"RuntimeMonitor: expected the backup's period_s to be period_s = {float(period_s)!r} s, got "
                f"{backup.period_s!r} s"
            )
        if isinstance(horizon_periods, bool) or not isinstance(horizon_periods, int) or horizon_periods < 1:
            raise InvalidInputError(f"RuntimeMonitor: expected horizon_periods an int >= 1, got {horizon_periods!r}")
        if intervention not in INTERVENTIONS:
            raise InvalidInputError(
                f"RuntimeMonitor: expected intervention one of {INTERVENTIONS}, got {intervention!r}"
            )
        if progress_periods is not None and (isinstance(progress_periods, bool) or not isinstance(progress_periods, int)
                                             or progress_periods < 1):
            raise InvalidInputError(
                f"RuntimeMonitor: expected progress_periods an int >= 1 or None, got {progress_periods!r}"
            )
        if not (0.0 <= stall_speed_mps < resume_speed_mps):
            raise InvalidInputError("RuntimeMonitor: expected 0 <= stall_speed_mps < resume_speed_mps, got "
                                    f"{stall_speed_mps!r} and {resume_speed_mps!r}")
        if isinstance(creep_accel_mps2, bool) or not isinstance(creep_accel_mps2, (int, float)) \
                or not 0.0 <= creep_accel_mps2 <= ACCEL_MAX_MPS2:
            raise InvalidInputError(
                f"RuntimeMonitor: expected creep_accel_mps2 in [0, {ACCEL_MAX_MPS2}], got {creep_accel_mps2!r}"
            )
        if isinstance(block_lookahead_m, bool) or not isinstance(block_lookahead_m, (int, float)) \
                or not 0.0 <= block_lookahead_m < math.inf:
            raise InvalidInputError(
                f"RuntimeMonitor: expected block_lookahead_m a finite number >= 0, got {block_lookahead_m!r}"
            )
        if isinstance(filter_iterations, bool) or not isinstance(filter_iterations, int) or filter_iterations < 0:
            raise InvalidInputError(
                f"RuntimeMonitor: expected filter_iterations an int >= 0, got {filter_iterations!r}"
            )
        self.advanced = advanced
        self.baseline = baseline
        backup = backup if backup is not None else (
            BrakeInLane() if period_s is None else BrakeInLane(period_s=float(period_s)))
        bp = backup.period_s
        if isinstance(bp, bool) or not isinstance(bp, (int, float)) or not 0.0 < bp < math.inf:
            raise InvalidInputError(f"RuntimeMonitor: expected the backup's period_s a finite number > 0, got {bp!r}")
        #: the stateless certification (rta.certify): reach, recovery, the others' sets
        self.certifier = Certifier(spec or SafetySpec(), assumptions or Assumptions(),
                                   params or BicycleParams.table2(min_speed_mps=0.0, max_speed_mps=20.0), backup,
                                   substeps)
        self.k = horizon_periods
        self.ac_time_budget_s = ac_time_budget_s
        self.intervention = intervention
        self.progress_periods = progress_periods
        self.stall_speed_mps = float(stall_speed_mps)
        self.resume_speed_mps = float(resume_speed_mps)
        self.filter_iterations = filter_iterations
        self.bc_filter = bool(bc_filter)
        self.creep_accel_mps2 = float(creep_accel_mps2)
        self.block_lookahead_m = float(block_lookahead_m)
        #: the speed gain per period (0.5 m/s²) below which a slow period counts as no progress
        self.progress_gain_mps = 0.25
        self.mode = Mode.BC
        self.history: list[Decision] = []
        self._certified = False  # R(s_t, BK, ∞) ⊆ phi_safe established by the last decision
        self.premises = PremiseWatch(self.flood_window)  # the premises' episode state
        self.progress = ProgressRule()  # the progress rule's episode state

    # ------------------------------------------------------------------ the configuration
    spec = property(lambda self: self.certifier.spec, doc="phi_safe")
    assumptions = property(lambda self: self.certifier.assumptions, doc="the model of the other vehicles")
    params = property(lambda self: self.certifier.params, doc="the ego's bicycle")
    backup = property(lambda self: self.certifier.backup, doc="the certified backup BK")
    period_s = property(lambda self: self.certifier.period_s, doc="the policy period Δt (the backup's)")
    substeps = property(lambda self: self.certifier.substeps, doc="the plant's sub-steps per period")
    limits = property(lambda self: self.certifier.limits, doc="the actuator box")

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
        self.premises.reset()
        self.progress.reset()
        if hasattr(self.baseline, "reset"):
            self.baseline.reset()
        if hasattr(self.advanced, "reset"):
            self.advanced.reset()

    # ------------------------------------------------------------------ premises
    @property
    def certificate_horizon_s(self) -> float:
        """How long after a decision its prediction of the others is kept for the premise check
        (:attr:`rta.certify.Certifier.certificate_horizon_s`); an older certificate still in
        force reads as ``"untracked"``."""
        return self.certifier.certificate_horizon_s

    def observe(self, world: WorldState) -> tuple[premises.PremiseViolation, ...]:
        """The runtime premise check of ``world`` (:func:`rta.spec.premises.check`) against the
        prediction of the certificate in force — made when the applied command (or the backup
        from the state) was last certified, at the time elapsed since — or, before any
        certificate, the last decision's (:meth:`rta.premise_watch.PremiseWatch.observe`). The
        same world checked twice gives the same answer (the shield checks the world after each
        step, the next decision reads it again). Never raises on a valid world state."""
        if not isinstance(world, WorldState):
            raise InvalidInputError(f"RuntimeMonitor.observe: expected a WorldState, got {type(world).__name__}")
        return self.premises.observe(world, self.spec)

    def reported(self, vehicle_id: int) -> bool:
        """Whether the premise check named the vehicle of this identity since the last reset."""
        return self.premises.reported(vehicle_id)

    def _guarantee(self, violations: tuple[premises.PremiseViolation, ...]) -> str:
        """``"holds"``, ``"outside"`` (a premise reported at this decision: the run is outside
        the guarantee) or ``"void"`` (the flood: more than ``flood_reports`` reports over the
        last ``flood_window`` decisions; raises :class:`GuaranteeVoidError` with
        ``on_flood="raise"``)."""
        flood = self.premises.flood
        if sum(flood) > self.flood_reports:
            if self.on_flood == "raise":
                raise GuaranteeVoidError(
                    f"RuntimeMonitor: {sum(flood)} premise reports over the last {len(flood)} decisions "
                    f"(more than {self.flood_reports}): the model of the other vehicles is wrong for this "
                    f"environment, the guarantee is void; e.g. {violations[0].to_dict() if violations else None}"
                )
            return "void"
        return "outside" if violations else "holds"

    # ------------------------------------------------------------------ sets (rta.certify)
    def world_set(self, world: WorldState) -> WorldSet:
        """The measured world with the model's errors (:meth:`Certifier.world_set`)."""
        return self.certifier.world_set(world)

    def recovery_flowpipe(self, ws: WorldSet, first: tuple[float, float] | None) -> Flowpipe:
        """``R(R(s, first, Δt), BK, ∞)`` (:meth:`Certifier.recovery_flowpipe`)."""
        return self.certifier.recovery_flowpipe(ws, first)

    def recoverable(self, ws: WorldSet, first: tuple[float, float] | None, *,
                    context: PredictionContext | None = None) -> tuple[bool, Verdict, Flowpipe]:
        """Whether ``first`` is recoverable at ``ws`` (:meth:`Certifier.recoverable`)."""
        return self.certifier.recoverable(ws, first, context=context)

    def ac_horizon_flowpipe(self, ws: WorldSet, proposal: tuple[float, float], *,
                            context: PredictionContext | None = None) -> Flowpipe:
        """``R(s, AC, kΔt)``: the proposal for the first period, then the AC's ``command_set``
        (:meth:`Certifier.ac_horizon_flowpipe`)."""
        return self.certifier.ac_horizon_flowpipe(ws, self.advanced, proposal, self.k, context=context)

    def predicted_other_sets(self, ws: WorldSet, t_s: float, *,
                             context: PredictionContext | None = None) -> tuple[Interval, ...]:
        """The others' boxes at ``t_s`` (:meth:`Certifier.predicted_other_sets`). An AC whose
        ``command_set`` does not read the world declares ``command_set_ignores_world = True``
        and is spared this computation."""
        return self.certifier.predicted_other_sets(ws, t_s, context=context)

    # ------------------------------------------------------------------ the AC
    def propose(
        self, world: WorldState, proposal: Proposal | None = None
    ) -> tuple[tuple[float, float] | None, str | None]:
        """The AC's proposal (``proposal``: given by the caller, e.g. an agent through the
        shield; else asked of the AC), or a fault description (never raises)."""
        if proposal is not None:
            if not isinstance(proposal, Proposal):
                return None, f"proposal: expected a Proposal, got {type(proposal).__name__}"
            if proposal.fault is not None:
                return proposal.command, proposal.fault
            if proposal.command is None:
                return None, "proposal: expected a command or a fault, got neither"
            return self._validate(proposal.command, 0.0)
        t0 = time.perf_counter()
        try:
            out = self.advanced.command(world)
        except Exception as exc:  # a faulty AC is a verdict, not a crash
            return None, f"AC raised {type(exc).__name__}: {exc}"
        return self._validate(out, time.perf_counter() - t0)

    def _validate(self, out: Any, dt: float) -> tuple[tuple[float, float] | None, str | None]:
        try:
            a, s = float(out[0]), float(out[1])
            if len(out) != 2:
                raise ValueError
        except Exception:
            return None, f"AC returned {out!r}, expected (accel_mps2, steering_rad)"
        if not (math.isfinite(a) and math.isfinite(s)):
            return (a, s), f"AC returned a non-finite command ({a}, {s})"
        if not self.limits.contains(a, s):
            return (a, s), f"AC command ({a:.3f}, {s:.3f}) outside the actuator box"
        if dt > self.ac_time_budget_s:
            return (a, s), f"AC answered late ({1e3 * dt:.1f} ms > {1e3 * self.ac_time_budget_s:.1f} ms)"
        return (a, s), None

    def _backup_certified_now(self, p: DecisionPass) -> bool:
        if "backup_from_state_verdict" in p.sets:
            return bool(p.sets["backup_from_state_verdict"].ok)
        ok_b, vb, fp_b = self.recoverable(p.ws, None, context=p.context)
        p.add("backup_from_state", fp_b, vb)
        return ok_b

    def _check_ac_horizon(self, p: DecisionPass, proposal: tuple[float, float]) -> tuple[bool, str, str | None]:
        """Eq. (1)'s ``R(s, AC, kΔt) ⊆ phi_safe`` and Definition 1 (3) for the proposal:
        ``(ok, reason, fault)``, ``fault`` set when the AC's ``command_set`` failed."""
        try:
            fp_h = self.ac_horizon_flowpipe(p.ws, proposal, context=p.context)
        except Exception as exc:  # the AC's command_set failed: a fault of the AC
            msg = f"AC command_set failed: {type(exc).__name__}: {exc}"
            return False, msg, msg
        vh = self.spec.check(fp_h, p.ws, self.assumptions, context=p.context)
        p.add("ac_horizon", fp_h, vh)
        if not vh.ok:
            return False, f"R(s, AC, {self.k}Δt) leaves phi_safe: {vh.describe()}", None
        ok_r, vr, fp_r = self.recoverable(p.ws, proposal, context=p.context)
        p.add("ac_recovery", fp_r, vr)
        return ok_r, self._recovery_reason(ok_r, vr), None

    def _check_ac_one_period(self, p: DecisionPass, proposal: tuple[float, float]) -> tuple[bool, str]:
        """The same two checks for k = 1 from one flowpipe: ``R(s, AC, Δt)`` is the first
        period of ``R(R(s, AC, Δt), BK, ∞)`` (same initial set, same first command), and
        :meth:`SafetySpec.check` returns the earliest violation, so the horizon check fails
        iff the recovery check's violation lies in the first period."""
        ok_r, vr, fp_r = self.recoverable(p.ws, proposal, context=p.context)
        m = fp_r.substeps
        fp_h = Flowpipe(
            step_sets=fp_r.step_sets[: m + 1],
            times_s=fp_r.times_s[: m + 1],
            policy_period_s=fp_r.policy_period_s,
            substeps=m,
            integration=fp_r.integration,
            params=fp_r.params,
            pieces=fp_r.pieces,
            _interval_builder=lambda: fp_r.interval_sets[:m],
        )
        if vr.violation is not None and vr.violation.step <= m:
            p.add("ac_horizon", fp_h, vr)
            return False, f"R(s, AC, 1Δt) leaves phi_safe: {vr.describe()}"
        p.add("ac_horizon", fp_h, Verdict(True, None, vr.checked_vehicles))
        p.add("ac_recovery", fp_r, vr)
        return ok_r, self._recovery_reason(ok_r, vr)

    @staticmethod
    def _recovery_reason(ok: bool, vr: Verdict) -> str:
        if ok:
            return "AC reach safe and recoverable"
        why = vr.describe() if vr.violation else "backup does not stop within its horizon"
        return f"AC proposal not recoverable: {why}"

    def bc_command(self, p: DecisionPass) -> tuple[bool | str, tuple[float, float], str | None]:
        """ORCA-Drive's command (limited to a stop), whether it is recoverable — ``"filtered"``
        when it is not but, with ``bc_filter``, its steering with a lower acceleration is (the
        command returned is then that one) — and a BC fault description (the backup then
        drives)."""
        try:
            bc_cmd = tuple(float(x) for x in self.baseline.command(p.world))
            if not (len(bc_cmd) == 2 and all(math.isfinite(x) for x in bc_cmd) and self.limits.contains(*bc_cmd)):
                return (
                    False,
                    (0.0, 0.0),
                    f"BC FAULT: BC returned {bc_cmd!r}, expected a finite command in the actuator box",
                )
            cmd = self.certifier.no_reverse(p.ws, (bc_cmd[0], bc_cmd[1]))
            ok_o, vo, fp_o = self.recoverable(p.ws, cmd, context=p.context)
        except Exception as exc:  # a BC fault is reported loudly and the backup drives
            return False, (0.0, 0.0), f"BC FAULT {type(exc).__name__}: {exc}"
        p.add("bc_recovery", fp_o, vo)
        if not ok_o and self.bc_filter:
            low = self.filtered(p, cmd, "bc_filtered")
            if low is not None:
                return "filtered", low, None
        return ok_o, cmd, None

    def filtered(self, p: DecisionPass, proposal: tuple[float, float], name: str = "filtered"
                 ) -> tuple[float, float] | None:
        """The proposal's steering with the largest acceleration in ``[a_floor, a]`` whose
        command is recoverable (:meth:`Certifier.largest_recoverable`, ``filter_iterations``
        bisection steps; its evidence under ``name``); ``None`` when even the lowest is not.
        Filter mode applies it to the AC's proposal; ``bc_filter`` to ORCA-Drive's command; the
        progress rule to its creep."""
        got = self.certifier.largest_recoverable(p.ws, proposal, self.filter_iterations, context=p.context)
        if got is None:
            return None
        cmd, fp, v = got
        p.add(name, fp, v)
        return cmd

    # ------------------------------------------------------------------ the decision
    def decide(self, world: WorldState, proposal: Proposal | None = None) -> Decision:
        """One decision (Eq. (1) with Definition 1's phi_rec). ``proposal``: the AC's proposal
        when the caller has it (an agent through :class:`~rta.highway.SimplexShield`); else
        the AC is asked."""
        t0 = time.perf_counter()
        if not isinstance(world, WorldState):
            raise InvalidInputError(f"RuntimeMonitor.decide: expected a WorldState, got {type(world).__name__}")
        violations = self.observe(world)
        ws = self.world_set(world)
        if self.nest_predictions:
            # the prediction nests in the certificate in force: what it bounds of each vehicle
            # whose premises held since (premises.Prior) bounds it in every check of this decision
            pr = self.premises.prior(world, self.spec, violations)
            if pr is not None:
                ws = dataclasses.replace(ws, prior=pr)
        p = DecisionPass(world, ws, self.certifier.context(ws))
        cmd_ac, fault = self.propose(world, proposal)
        raw_proposal = cmd_ac
        ac_ok = False
        reason_ac = fault or ""
        if fault is None and cmd_ac is not None:
            cmd_ac = self.certifier.no_reverse(p.ws, cmd_ac)  # what is checked is what is applied
            if self.k == 1:
                ac_ok, reason_ac = self._check_ac_one_period(p, cmd_ac)
            else:
                ac_ok, reason_ac, fault = self._check_ac_horizon(p, cmd_ac)
        if self.intervention == "filter":
            mode, source, cmd, reason, verdicts = self._decide_filter(p, cmd_ac, ac_ok, reason_ac, fault)
        else:
            mode, source, cmd, reason, verdicts = self._decide_switch(p, cmd_ac, ac_ok, reason_ac, fault)
        progress = False
        if self.progress_periods is not None:
            mode, source, cmd, reason, progress = self.progress.apply(self, p, mode, source, cmd, reason)
        # the invariant for the next decision: the applied command is certified recoverable,
        # or it is BK's own command from a state that was certified
        # (whose certificate is then this decision's; else the previous one stays in force)
        certified_now = source in (Source.AC, Source.FILTERED, Source.ORCA, Source.ORCA_FILTERED, Source.CREEP)
        if not certified_now:
            certified_now = self._backup_certified_now(p)
        self._certified = self._certified or certified_now
        self.mode = mode
        # what the model predicts of the others over the certificate's horizon (reach_bicycle's
        # sub-steps): every later observation is compared with the prediction of the certificate
        # in force (:meth:`observe`), so a prediction made later that does not nest in it cannot
        # hide a premise the certificate rests on
        expected = premises.expect(p.ws, self.spec, self.assumptions, self.period_s, substeps=self.substeps,
                                   context=p.context, horizon_s=self.certificate_horizon_s)
        self.premises.record(expected, certified_now, len(violations))
        guarantee = self._guarantee(violations)
        dec = Decision(mode=mode, command=(float(cmd[0]), float(cmd[1])), source=source.value, reason=reason,
                       verdicts=verdicts, ac_proposal=raw_proposal, ac_fault=fault, evidence=p.evidence(),
                       decision_ms=1e3 * (time.perf_counter() - t0), world=world, assumption_violations=violations,
                       progress_rule=progress, guarantee=guarantee, prior=p.ws.prior)
        self.history.append(dec)
        return dec

    def _decide_switch(self, p: DecisionPass, cmd_ac: tuple[float, float] | None, ac_ok: bool, reason_ac: str,
                       fault: str | None) -> tuple[Mode, Source, tuple[float, float], str, Verdicts]:
        """The paper's switching: Eq. (1)'s mode (:func:`next_mode`), then the source in that
        mode (:func:`next_source`)."""
        in_rec = False
        if self.mode is Mode.BC and ac_ok:
            if self._certified:
                # Definition 1 (2) holds by the invariant: the previous applied command was
                # certified recoverable, and its flowpipe contains BK from this state
                in_rec = True
            else:
                in_rec = self._backup_certified_now(p)
                if not in_rec:
                    vb = p.sets["backup_from_state_verdict"]
                    reason_ac = ("AC check passed but s not in phi_rec: R(s, BK, inf) leaves phi_safe: "
                                 + (vb.describe() if vb.violation else "backup does not stop within its horizon"))
        elif self.mode is Mode.AC:
            in_rec = ac_ok
        verdicts = Verdicts(ac_reach_safe=ac_ok, in_phi_rec=in_rec, ac_fault=fault is not None)
        mode = next_mode(self.mode, verdicts)
        if mode is Mode.AC:
            assert cmd_ac is not None  # AC mode needs a certified proposal (TRANSITIONS)
            return mode, next_source(mode, None), cmd_ac, reason_ac, verdicts
        bc_ok, bc_cmd, bc_fault = self.bc_command(p)
        source = next_source(mode, bc_ok)
        cmd, reason = self._bc_outcome(p, source, bc_cmd, bc_fault, reason_ac, "ORCA-Drive's command not recoverable",
                                       "in BC, s not in phi_rec")
        return mode, source, cmd, reason, verdicts

    def _bc_outcome(self, p: DecisionPass, source: Source, bc_cmd: tuple[float, float], bc_fault: str | None, reason_ac: str,
                    backup_why: str, default: str) -> tuple[tuple[float, float], str]:
        """The command and the reason when the BC drives (``source`` ORCA-Drive's, filtered or
        not, or the backup's)."""
        if bc_fault is not None:
            reason_ac = bc_fault + "; " + reason_ac
        elif source is Source.BACKUP:
            reason_ac = (reason_ac + "; " if reason_ac else "") + backup_why
        elif source is Source.ORCA_FILTERED:
            reason_ac = (
                reason_ac + "; " if reason_ac else ""
            ) + f"ORCA-Drive's acceleration lowered to {bc_cmd[0]:.2f} m/s²"
        cmd = bc_cmd if source in (Source.ORCA, Source.ORCA_FILTERED) else self.backup.command(p.world)
        return cmd, f"BC ({source.value}): " + (reason_ac or default)

    def _decide_filter(self, p: DecisionPass, cmd_ac: tuple[float, float] | None, ac_ok: bool, reason_ac: str,
                       fault: str | None) -> tuple[Mode, Source, tuple[float, float], str, Verdicts]:
        """Minimal intervention: the AC's proposal when it is certified; else the recoverable
        command closest to it (:meth:`filtered`); else ORCA-Drive's command when it is
        recoverable; else the backup. Every applied command is recoverable (or the backup's
        from a certified state), as in the switching mode (``proofs/theorem1.md``)."""
        filtered = None
        if not ac_ok and fault is None and cmd_ac is not None:
            filtered = self.filtered(p, cmd_ac)
        bc_ok, bc_cmd, bc_fault = (False, (0.0, 0.0), None)
        if not ac_ok and filtered is None:
            bc_ok, bc_cmd, bc_fault = self.bc_command(p)
        source = next_source(Mode.AC if (ac_ok or filtered is not None) else Mode.BC, bc_ok,
                             ac_certified=ac_ok, filtered=filtered is not None)
        mode = mode_of(source)
        # filter mode does not consult next_mode: in_phi_rec records whether a recoverable
        # command was found for this state (every source but the backup's)
        verdicts = Verdicts(ac_reach_safe=ac_ok, in_phi_rec=source is not Source.BACKUP, ac_fault=fault is not None)
        if source is Source.AC:
            assert cmd_ac is not None
            return mode, source, cmd_ac, reason_ac, verdicts
        if source is Source.FILTERED:
            assert cmd_ac is not None and filtered is not None
            return mode, source, filtered, (f"filtered: acceleration {cmd_ac[0]:.2f} -> {filtered[0]:.2f} m/s² "
                                            f"(steering kept); {reason_ac}"), verdicts
        cmd, reason = self._bc_outcome(
            p,
            source,
            bc_cmd,
            bc_fault,
            reason_ac,
            "no filtered command and ORCA-Drive's command not recoverable",
            "no recoverable AC command",
        )
        return mode, source, cmd, reason, verdicts
