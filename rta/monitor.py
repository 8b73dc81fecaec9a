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
from rta import ac_check, intervention
from rta.backup import BrakeInLane
from rta.certify import Certifier
from rta.constants import ACCEL_MAX_MPS2, SUBSTEPS_PER_PERIOD
from rta.decision import Decision, DecisionPass, Evidence, Proposal, reason_of
from rta.mode_manager import Mode, Source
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
        for name, val, lo in (("flood_reports", flood_reports, 1), ("flood_window", flood_window, 1),
                              ("substeps", substeps, 1), ("horizon_periods", horizon_periods, 1),
                              ("progress_periods", progress_periods, 1), ("filter_iterations", filter_iterations, 0)):
            if (val is not None or name != "progress_periods") and (isinstance(val, bool) or not isinstance(val, int)
                                                                    or val < lo):
                extra = " or None" if name == "progress_periods" else ""
                raise InvalidInputError(f"RuntimeMonitor: expected {name} an int >= {lo}{extra}, got {val!r}")
        if on_flood not in ("report", "raise"):
            raise InvalidInputError(f"RuntimeMonitor: expected on_flood 'report' or 'raise', got {on_flood!r}")
        if intervention not in INTERVENTIONS:
            raise InvalidInputError(f"RuntimeMonitor: expected intervention one of {INTERVENTIONS}, got {intervention!r}")
        for name, val, lo, hi, what in (("period_s", period_s, 0.0, math.inf, "a finite number > 0"),
                                        ("creep_accel_mps2", creep_accel_mps2, 0.0, ACCEL_MAX_MPS2,
                                         f"in [0, {ACCEL_MAX_MPS2}]"),
                                        ("block_lookahead_m", block_lookahead_m, 0.0, math.inf, "a finite number >= 0")):
            if val is None and name == "period_s":
                continue
            if isinstance(val, bool) or not isinstance(val, (int, float)) or not (
                    (lo < val < hi) if name == "period_s" else (lo <= val <= hi and math.isfinite(val))):
                raise InvalidInputError(f"RuntimeMonitor: expected {name} {what}, got {val!r}")
        if backup is not None and period_s is not None and abs(float(backup.period_s) - float(period_s)) > 1e-12:
            raise InvalidInputError(f"RuntimeMonitor: expected the backup's period_s to be period_s = "
                                    f"{float(period_s)!r} s, got {backup.period_s!r} s")
        if not (0.0 <= stall_speed_mps < resume_speed_mps):
            raise InvalidInputError("RuntimeMonitor: expected 0 <= stall_speed_mps < resume_speed_mps, got "
                                    f"{stall_speed_mps!r} and {resume_speed_mps!r}")
        #: the guarantee is void (``Decision.guarantee``; with ``on_flood="raise"`` a
        #: GuaranteeVoidError) while the premise check reported more than ``flood_reports``
        #: violations over the last ``flood_window`` decisions: the model is plainly wrong here
        self.flood_reports, self.flood_window, self.on_flood = flood_reports, flood_window, on_flood
        #: each decision's prediction of the others is intersected with the certificate in force
        #: where its premises held (premises.Prior): the induction step's nesting
        self.nest_predictions = bool(nest_predictions)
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
        self.certified = False  # R(s_t, BK, ∞) ⊆ phi_safe established by the last decision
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
        self.certified = False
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
            return ac_check.validate(proposal.command, 0.0, self.limits, self.ac_time_budget_s)
        t0 = time.perf_counter()
        try:
            out = self.advanced.command(world)
        except Exception as exc:  # a faulty AC is a verdict, not a crash
            return None, f"AC raised {type(exc).__name__}: {exc}"
        return ac_check.validate(out, time.perf_counter() - t0, self.limits, self.ac_time_budget_s)

    def backup_certified_now(self, p: DecisionPass) -> bool:
        if "backup_from_state_verdict" in p.sets:
            return bool(p.sets["backup_from_state_verdict"].ok)
        ok_b, vb, fp_b = self.recoverable(p.ws, None, context=p.context)
        p.add("backup_from_state", fp_b, vb)
        return ok_b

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
                ac_ok, reason_ac = ac_check.check_one_period(self, p, cmd_ac)
            else:
                ac_ok, reason_ac, fault = ac_check.check_horizon(self, p, cmd_ac)
        policy = intervention.decide_filter if self.intervention == "filter" else intervention.decide_switch
        mode, source, cmd, reason, verdicts = policy(self, p, cmd_ac, ac_ok, reason_ac, fault)
        progress = False
        if self.progress_periods is not None:
            mode, source, cmd, reason, progress = self.progress.apply(self, p, mode, source, cmd, reason)
        # the invariant for the next decision: the applied command is certified recoverable,
        # or it is BK's own command from a state that was certified
        # (whose certificate is then this decision's; else the previous one stays in force)
        certified_now = source in (Source.AC, Source.FILTERED, Source.ORCA, Source.ORCA_FILTERED, Source.CREEP)
        if not certified_now:
            certified_now = self.backup_certified_now(p)
        self.certified = self.certified or certified_now
        self.mode = mode
        # what the model predicts of the others over the certificate's horizon (reach_bicycle's
        # sub-steps): every later observation is compared with the prediction of the certificate
        # in force (:meth:`observe`), so a prediction made later that does not nest in it cannot
        # hide a premise the certificate rests on
        expected = premises.expect(p.ws, self.spec, self.assumptions, self.period_s, substeps=self.substeps,
                                   context=p.context, horizon_s=self.certificate_horizon_s)
        self.premises.record(expected, certified_now, len(violations))
        guarantee = self._guarantee(violations)
        evidence = p.evidence()
        dec = Decision(mode=mode, command=(float(cmd[0]), float(cmd[1])), source=source.value, reason=reason,
                       verdicts=verdicts, ac_proposal=raw_proposal, ac_fault=fault, evidence=evidence,
                       decision_ms=1e3 * (time.perf_counter() - t0), world=world, assumption_violations=violations,
                       progress_rule=progress, guarantee=guarantee, prior=p.ws.prior,
                       why=reason_of(verdicts, fault, evidence, progress))
        self.history.append(dec)
        return dec
