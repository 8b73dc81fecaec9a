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

import collections
import dataclasses
import math
import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from reach import BicycleParams, CorrelatedInputSet, Flowpipe, Interval, Zonotope, reach_bicycle
from reach.errors import GuaranteeVoidError, InvalidInputError
from rta.constants import ACCEL_MAX_MPS2, POLICY_PERIOD_S, TARGET_LANE
from rta.controllers.base import ActuatorLimits
from rta.mode_manager import Mode, Source, Verdicts, next_mode, next_source
from rta.spec import Assumptions, SafetySpec, Verdict, premises
from rta.spec.prediction import predict_others
from rta.world import WorldSet, WorldState

__all__ = ["BrakeInLane", "RuntimeMonitor", "Decision", "Proposal", "Evidence", "INTERVENTIONS"]

#: How the monitor intervenes when the AC's proposal is not certified: ``"switch"`` (the
#: paper's Simplex: the BC drives until s is in phi_rec again) or ``"filter"`` (the
#: recoverable command closest to the proposal: its steering with the largest accepted
#: acceleration, then ORCA-Drive's command, then the backup).
INTERVENTIONS = ("switch", "filter")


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


@dataclass(frozen=True)
class Proposal:
    """What the AC proposes for one decision: a command ``(accel_mps2, steering_rad)``, or a
    fault that says what came instead (``command`` then ``None``, or the offending values)."""

    command: tuple[float, float] | None
    fault: str | None = None


#: the evidence's flowpipe and verdict fields, by the names Decision.flowpipes / checks use
_CREEP_FIRST_MPS = 4.0  # below this speed, behind a block, the progress rule tries the creep first
def _blocked_why(lane: int | None) -> str:
    return f"a standing vehicle ahead in the ego's lane and ORCA-Drive plans lane {lane}"


_CREEP_ROLLING_MPS = 0.5  # the creep may brake while the ego rolls faster than this (its steering acts)
_EVIDENCE_KEYS = ("ac_horizon", "ac_recovery", "filtered", "bc_recovery", "bc_filtered", "creep", "backup_from_state")


@dataclass(frozen=True)
class Evidence:
    """The reachable sets and spec verdicts behind one decision (``None``: not computed).

    ``ac_horizon``: ``R(s, AC, kΔt)``; ``ac_recovery``: ``R(R(s, AC, Δt), BK, ∞)``;
    ``filtered``: the recovery flowpipe of the filtered command (filter mode); ``bc_recovery``:
    that of ORCA-Drive's command; ``bc_filtered``: that of ORCA-Drive's filtered command;
    ``creep``: that of the progress rule's creep; ``backup_from_state``: ``R(s, BK, ∞)``. Each ``*_verdict`` is
    the spec's verdict on the flowpipe of the same name.
    """

    ac_horizon: Flowpipe | None = field(default=None, repr=False)
    ac_horizon_verdict: Verdict | None = None
    ac_recovery: Flowpipe | None = field(default=None, repr=False)
    ac_recovery_verdict: Verdict | None = None
    filtered: Flowpipe | None = field(default=None, repr=False)
    filtered_verdict: Verdict | None = None
    bc_recovery: Flowpipe | None = field(default=None, repr=False)
    bc_recovery_verdict: Verdict | None = None
    bc_filtered: Flowpipe | None = field(default=None, repr=False)
    bc_filtered_verdict: Verdict | None = None
    creep: Flowpipe | None = field(default=None, repr=False)
    creep_verdict: Verdict | None = None
    backup_from_state: Flowpipe | None = field(default=None, repr=False)
    backup_from_state_verdict: Verdict | None = None

    @property
    def flowpipes(self) -> dict[str, Flowpipe]:
        """The computed flowpipes by name (a fresh dict)."""
        return {k: getattr(self, k) for k in _EVIDENCE_KEYS if getattr(self, k) is not None}

    @property
    def checks(self) -> dict[str, Verdict]:
        """The computed verdicts by name (a fresh dict)."""
        return {k: getattr(self, k + "_verdict") for k in _EVIDENCE_KEYS if getattr(self, k + "_verdict") is not None}


class _Pass:
    """One decision's working state: the world set, the prediction cache shared by every spec
    check and every ``command_set`` of this decision, and the evidence as it is gathered."""

    __slots__ = ("world", "ws", "cache", "sets")

    def __init__(self, world: WorldState, ws: WorldSet) -> None:
        self.world = world
        self.ws = ws
        self.cache: dict[Any, Any] = {}
        self.sets: dict[str, Any] = {}

    def add(self, name: str, fp: Flowpipe | None, verdict: Verdict | None) -> None:
        if fp is not None:
            self.sets[name] = fp
        if verdict is not None:
            self.sets[name + "_verdict"] = verdict

    def evidence(self) -> Evidence:
        return Evidence(**self.sets)


@dataclass
class Decision:
    """One decision of the monitor.

    Attributes:
        mode: the mode for the coming period.
        command: (accel_mps2, steering_rad) applied.
        source: ``"ac"``, ``"ac-filtered"`` (filter mode), ``"orca-drive"``, ``"orca-filtered"``
            (``bc_filter``), ``"creep"`` (the progress rule) or ``"backup"``.
        reason: which check passed or failed, on which vehicle and sub-step.
        verdicts: the mode manager's inputs.
        ac_proposal: what the AC proposed (None if it faulted before answering).
        ac_fault: the fault description, if any.
        evidence: the reachable sets and verdicts behind the decision (:class:`Evidence`;
            ``flowpipes`` and ``checks`` give them by name).
        decision_ms: wall time of the decision.
        world: the world state decided on (for replay).
        assumption_violations: the other vehicles' observed states that the model did not
            predict at the previous decision (:mod:`rta.spec.premises`): while any is
            reported, the run is outside the guarantee.
        progress_rule: the progress rule made the BC drive (liveness, not safety).
        guarantee: ``"holds"``; ``"outside"`` while a premise is reported (the run is outside
            the guarantee); ``"void"`` while the reports flood (the model is plainly wrong for
            this environment: :meth:`RuntimeMonitor._guarantee`).
        prior: what the certificate in force bounded of the others in this decision's checks
            (:class:`rta.spec.premises.Prior`; ``None``: nothing nested).
    """

    mode: Mode
    command: tuple[float, float]
    source: str
    reason: str
    verdicts: Verdicts
    ac_proposal: tuple[float, float] | None
    ac_fault: str | None
    evidence: Evidence = field(default_factory=Evidence, repr=False)
    decision_ms: float = 0.0
    world: WorldState | None = field(default=None, repr=False)
    assumption_violations: tuple[premises.PremiseViolation, ...] = ()
    progress_rule: bool = False
    guarantee: str = "holds"
    prior: premises.Prior | None = field(default=None, repr=False)

    @property
    def flowpipes(self) -> dict[str, Flowpipe]:
        return self.evidence.flowpipes

    @property
    def checks(self) -> dict[str, Verdict]:
        return self.evidence.checks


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
        substeps: int = 5,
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
        self.spec = spec or SafetySpec()
        self.assumptions = assumptions or Assumptions()
        self.k = horizon_periods
        self.ac_time_budget_s = ac_time_budget_s
        self.params = params or BicycleParams.table2(min_speed_mps=0.0, max_speed_mps=20.0)
        self.backup = backup if backup is not None else (
            BrakeInLane() if period_s is None else BrakeInLane(period_s=float(period_s)))
        bp = self.backup.period_s
        if isinstance(bp, bool) or not isinstance(bp, (int, float)) or not 0.0 < bp < math.inf:
            raise InvalidInputError(f"RuntimeMonitor: expected the backup's period_s a finite number > 0, got {bp!r}")
        #: the policy period Δt (the backup's) and the simulation sub-steps per period: every
        #: reach call, the prediction grid and the premise expectation use them
        self.period_s = float(bp)
        self.substeps = substeps
        self.limits = ActuatorLimits(self.params.accel_min_mps2, self.params.accel_max_mps2,
                                     self.params.steering_max_rad)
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
        self._expected: premises.Expectation | None = None  # the last decision's prediction
        self._cert_expected: premises.Expectation | None = None  # the prediction of the certificate in force
        self._observed: tuple[float, WorldState, tuple[premises.PremiseViolation, ...]] | None = None
        self._flood: collections.deque[int] = collections.deque(maxlen=self.flood_window)
        self._reported_ids: set[int] = set()
        self._since_cert: set[int] = set()  # identities reported since the certificate in force
        self._stalled = 0  # consecutive slow periods without a speed gain (the progress rule)
        self._v_prev: float | None = None
        self._progress_hold = False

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
        self._cert_expected = None
        self._observed = None
        self._flood.clear()
        self._reported_ids = set()
        self._since_cert = set()
        self._stalled = 0
        self._v_prev = None
        self._progress_hold = False
        if hasattr(self.baseline, "reset"):
            self.baseline.reset()
        if hasattr(self.advanced, "reset"):
            self.advanced.reset()

    # ------------------------------------------------------------------ premises
    @property
    def certificate_horizon_s(self) -> float:
        """How long after a decision its prediction of the others is kept for the premise check:
        the prediction cache's grid, or the longest recovery flowpipe (one period of the first
        command at full throttle, then the backup from the ego's top speed, plus one period)
        when that is longer; an older certificate still in force reads as ``"untracked"``."""
        dt = self.period_s / self.substeps
        v_top = float(self.params.max_speed_mps) + max(float(self.params.accel_max_mps2), 0.0) * self.period_s
        longest = (self._stop_periods(v_top) + 2) * self.period_s
        return max(SafetySpec._CACHE_SUBSTEPS * dt, math.ceil(longest / dt - 1e-9) * dt)

    def observe(self, world: WorldState) -> tuple[premises.PremiseViolation, ...]:
        """The runtime premise check of ``world`` (:func:`rta.spec.premises.check`) against the
        prediction of the certificate in force — made when the applied command (or the backup
        from the state) was last certified, at the time elapsed since — or, before any
        certificate, the last decision's. The same world checked twice gives the same answer
        (the shield checks the world after each step, the next decision reads it again).
        Never raises on a valid world state."""
        if not isinstance(world, WorldState):
            raise InvalidInputError(f"RuntimeMonitor.observe: expected a WorldState, got {type(world).__name__}")
        if self._observed is not None and self._observed[1] is world:
            return self._observed[2]
        ref = self._cert_expected if self._cert_expected is not None else self._expected
        found = premises.check(ref, world, self.spec)
        if ref is not None and ref is not self._expected and self._expected is not None:
            # the last decision's own one-period prediction too (its lane-change freedom is
            # the freshest); each premise and vehicle reported once
            seen = {(v.vehicle, v.premise) for v in found}
            found = found + tuple(v for v in premises.check(self._expected, world, self.spec)
                                  if (v.vehicle, v.premise) not in seen)
        ids = {world.others[v.vehicle].vehicle_id for v in found if v.vehicle >= 0}
        self._reported_ids.update(ids)
        self._since_cert.update(ids)
        self._observed = (world.time_s, world, found)
        return found

    def reported(self, vehicle_id: int) -> bool:
        """Whether the premise check named the vehicle of this identity since the last reset."""
        return vehicle_id in self._reported_ids

    def _guarantee(self, violations: tuple[premises.PremiseViolation, ...]) -> str:
        """``"holds"``, ``"outside"`` (a premise reported at this decision: the run is outside
        the guarantee) or ``"void"`` (the flood: more than ``flood_reports`` reports over the
        last ``flood_window`` decisions; raises :class:`GuaranteeVoidError` with
        ``on_flood="raise"``)."""
        if sum(self._flood) > self.flood_reports:
            if self.on_flood == "raise":
                raise GuaranteeVoidError(
                    f"RuntimeMonitor: {sum(self._flood)} premise reports over the last {len(self._flood)} decisions "
                    f"(more than {self.flood_reports}): the model of the other vehicles is wrong for this "
                    f"environment, the guarantee is void; e.g. {violations[0].to_dict() if violations else None}"
                )
            return "void"
        return "outside" if violations else "holds"

    # ------------------------------------------------------------------ sets
    def world_set(self, world: WorldState) -> WorldSet:
        A = self.assumptions
        return WorldSet.around(
            world, position_m=A.position_error_m, heading_rad=A.heading_error_rad, speed_mps=A.speed_error_mps
        )

    def _stop_periods(self, v_max: float) -> int:
        return int(math.ceil(max(v_max, 0.0) / (self.backup.brake_mps2 * self.period_s) + 1e-9)) + 1

    def recovery_flowpipe(self, ws: WorldSet, first: tuple[float, float] | None) -> Flowpipe:
        """``R(R(s, first, Δt), BK, ∞)`` as a finite flowpipe (``first=None``: BK from s),
        ending when the backup has stopped the ego."""
        S0 = ws.ego_set
        v_max = float(S0.upper[3]) + (max(first[0], 0.0) * self.period_s if first else 0.0)
        n = self._stop_periods(v_max) + (1 if first else 0)

        def inputs(period: int, S: Zonotope) -> Any:
            if first is not None and period == 0:
                return Interval([first[0], first[1]], [first[0], first[1]])
            return self.backup.input_set(S)

        return reach_bicycle(S0, inputs, n, policy_period_s=self.period_s, substeps=self.substeps, params=self.params,
                             order=6.0)

    def _stopped(self, fp: Flowpipe) -> bool:
        h = fp.final_set.interval_hull()
        return float(h.upper[3]) <= 1e-3 and float(h.lower[3]) >= -1e-3

    def recoverable(self, ws: WorldSet, first: tuple[float, float] | None, *,
                    cache: dict[Any, Any] | None = None) -> tuple[bool, Verdict, Flowpipe]:
        """Whether ``first`` (``None``: the backup from now) is recoverable at ``ws``:
        ``R(R(s, first, Δt), BK, ∞) ⊆ phi_safe``. ``cache``: a decision's prediction cache."""
        fp = self.recovery_flowpipe(ws, first)
        stopped = self._stopped(fp)
        v = self.spec.check(fp, ws, self.assumptions, cache=cache, standing_tail=stopped)
        if v.ok and not stopped:
            return False, Verdict(False, None, v.checked_vehicles), fp
        return v.ok, v, fp

    def ac_horizon_flowpipe(self, ws: WorldSet, proposal: tuple[float, float], *,
                            cache: dict[Any, Any] | None = None) -> Flowpipe:
        """``R(s, AC, kΔt)``: the proposal for the first period, then the AC's command_set."""
        S0 = ws.ego_set

        def inputs(period: int, S: Zonotope) -> Any:
            if period == 0:
                return Interval([proposal[0], proposal[1]], [proposal[0], proposal[1]])
            h = S.interval_hull()
            ego_box = Interval(h.lower, h.upper)
            if getattr(self.advanced, "command_set_ignores_world", False):
                others = ws.other_sets  # its bound does not read the world (declared)
            else:
                others = self.predicted_other_sets(ws, period * self.period_s, cache=cache)
            if hasattr(self.advanced, "input_set"):  # a bound that shares the state set's generators
                return self.advanced.input_set(S, WorldSet(ws.nominal, ego_box, others))
            return self.advanced.command_set(WorldSet(ws.nominal, ego_box, others))

        return reach_bicycle(S0, inputs, self.k, policy_period_s=self.period_s, substeps=self.substeps,
                             params=self.params)

    def predicted_other_sets(
        self, ws: WorldSet, t_s: float, *, cache: dict[Any, Any] | None = None
    ) -> tuple[Interval, ...]:
        """Boxes over (x, y, heading, speed) containing every other vehicle's state at time
        ``t_s`` under the assumptions (centre from ``reach.other_vehicle_reach_bounds``, heading
        within the assumption's bound, speed within the acceleration and speed bounds), from
        the prediction on the sub-step grid (``period_s / substeps``, 0.1 s in Table II) over
        ``[0, t_s]`` (the chain bound's "lowest so far" needs the times before ``t_s``), shared
        through ``cache`` by every period of a decision.
        An AC whose ``command_set`` does not read the world declares
        ``command_set_ignores_world = True`` and is spared this computation."""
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
            pred = predict_others(ws, self.spec, A, times, blind_lanes=blind)
        else:
            pred = self.spec.predict(ws, A, times, blind, np.ones(len(ws.nominal.others), dtype=bool), cache)
        out = []
        for i, o in enumerate(ws.nominal.others):
            b = pred.bounds[i]
            h = (abs(o.heading_rad) if o.crashed else max(b.heading_max_rad, abs(o.heading_rad))) + A.heading_error_rad
            out.append(Interval([pred.centre_lo[i, -1, 0], pred.centre_lo[i, -1, 1], -h, pred.speed_lo[i, -1]],
                                [pred.centre_hi[i, -1, 0], pred.centre_hi[i, -1, 1], h, pred.speed_hi[i, -1]]))
        return tuple(out)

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

    def _backup_certified_now(self, p: _Pass) -> bool:
        if "backup_from_state_verdict" in p.sets:
            return bool(p.sets["backup_from_state_verdict"].ok)
        ok_b, vb, fp_b = self.recoverable(p.ws, None, cache=p.cache)
        p.add("backup_from_state", fp_b, vb)
        return ok_b

    def _check_ac_horizon(self, p: _Pass, proposal: tuple[float, float]) -> tuple[bool, str, str | None]:
        """Eq. (1)'s ``R(s, AC, kΔt) ⊆ phi_safe`` and Definition 1 (3) for the proposal:
        ``(ok, reason, fault)``, ``fault`` set when the AC's ``command_set`` failed."""
        try:
            fp_h = self.ac_horizon_flowpipe(p.ws, proposal, cache=p.cache)
        except Exception as exc:  # the AC's command_set failed: a fault of the AC
            msg = f"AC command_set failed: {type(exc).__name__}: {exc}"
            return False, msg, msg
        vh = self.spec.check(fp_h, p.ws, self.assumptions, cache=p.cache)
        p.add("ac_horizon", fp_h, vh)
        if not vh.ok:
            return False, f"R(s, AC, {self.k}Δt) leaves phi_safe: {vh.describe()}", None
        ok_r, vr, fp_r = self.recoverable(p.ws, proposal, cache=p.cache)
        p.add("ac_recovery", fp_r, vr)
        return ok_r, self._recovery_reason(ok_r, vr), None

    def _check_ac_one_period(self, p: _Pass, proposal: tuple[float, float]) -> tuple[bool, str]:
        """The same two checks for k = 1 from one flowpipe: ``R(s, AC, Δt)`` is the first
        period of ``R(R(s, AC, Δt), BK, ∞)`` (same initial set, same first command), and
        :meth:`SafetySpec.check` returns the earliest violation, so the horizon check fails
        iff the recovery check's violation lies in the first period."""
        ok_r, vr, fp_r = self.recoverable(p.ws, proposal, cache=p.cache)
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

    def _no_reverse(self, ws: WorldSet, cmd: tuple[float, float]) -> tuple[float, float]:
        """The ego never reverses: a braking command harder than what stops it within the
        period (``a >= -v_min / Δt``, the lowest speed of its state set) is limited to the stop.
        highway-env's speed clip lets ``a < 0`` at a standstill move the ego backwards."""
        v_min = max(float(ws.ego_set.lower[3]), 0.0)
        a_floor = -v_min / self.backup.period_s
        return (max(cmd[0], a_floor), cmd[1]) if cmd[0] < a_floor else cmd

    def _bc_command(self, p: _Pass) -> tuple[bool | str, tuple[float, float], str | None]:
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
            cmd = self._no_reverse(p.ws, (bc_cmd[0], bc_cmd[1]))
            ok_o, vo, fp_o = self.recoverable(p.ws, cmd, cache=p.cache)
        except Exception as exc:  # a BC fault is reported loudly and the backup drives
            return False, (0.0, 0.0), f"BC FAULT {type(exc).__name__}: {exc}"
        p.add("bc_recovery", fp_o, vo)
        if not ok_o and self.bc_filter:
            low = self._filtered(p, cmd, "bc_filtered")
            if low is not None:
                return "filtered", low, None
        return ok_o, cmd, None

    def _filtered(self, p: _Pass, proposal: tuple[float, float], name: str = "filtered") -> tuple[float, float] | None:
        """The proposal's steering with the largest acceleration in ``[a_floor, a]`` whose
        command is recoverable (bisection, ``filter_iterations`` steps on the same reach and
        spec check; its evidence under ``name``); ``None`` when even the lowest is not. Filter
        mode applies it to the AC's proposal; ``bc_filter`` to ORCA-Drive's command."""
        a_prop, steer = proposal
        lo = self._no_reverse(p.ws, (self.limits.accel_min_mps2, steer))[0]
        if lo >= a_prop:
            return None
        ok, v, fp = self.recoverable(p.ws, (lo, steer), cache=p.cache)
        if not ok:
            return None
        best, best_fp, best_v, hi = lo, fp, v, a_prop
        for _ in range(self.filter_iterations):
            mid = 0.5 * (best + hi)
            ok, v, fp = self.recoverable(p.ws, (mid, steer), cache=p.cache)
            if ok:
                best, best_fp, best_v = mid, fp, v
            else:
                hi = mid
        p.add(name, best_fp, best_v)
        return (best, steer)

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
            pr = premises.prior(self._cert_expected, world, self.spec, self._since_cert, violations)
            if pr is not None:
                ws = dataclasses.replace(ws, prior=pr)
        p = _Pass(world, ws)
        cmd_ac, fault = self.propose(world, proposal)
        raw_proposal = cmd_ac
        ac_ok = False
        reason_ac = fault or ""
        if fault is None and cmd_ac is not None:
            cmd_ac = self._no_reverse(p.ws, cmd_ac)  # what is checked is what is applied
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
            mode, source, cmd, reason, progress = self._progress_rule(p, mode, source, cmd, reason)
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
        self._expected = premises.expect(p.ws, self.spec, self.assumptions, self.period_s, substeps=self.substeps,
                                         cache=p.cache, horizon_s=self.certificate_horizon_s)
        if certified_now or self._cert_expected is None:
            self._cert_expected = self._expected
            self._since_cert = set()
        self._flood.append(len(violations))
        guarantee = self._guarantee(violations)
        dec = Decision(mode=mode, command=(float(cmd[0]), float(cmd[1])), source=source.value, reason=reason,
                       verdicts=verdicts, ac_proposal=raw_proposal, ac_fault=fault, evidence=p.evidence(),
                       decision_ms=1e3 * (time.perf_counter() - t0), world=world, assumption_violations=violations,
                       progress_rule=progress, guarantee=guarantee, prior=p.ws.prior)
        self.history.append(dec)
        return dec

    def _decide_switch(self, p: _Pass, cmd_ac: tuple[float, float] | None, ac_ok: bool, reason_ac: str,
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
        bc_ok, bc_cmd, bc_fault = self._bc_command(p)
        source = next_source(mode, bc_ok)
        cmd, reason = self._bc_outcome(p, source, bc_cmd, bc_fault, reason_ac, "ORCA-Drive's command not recoverable",
                                       "in BC, s not in phi_rec")
        return mode, source, cmd, reason, verdicts

    def _bc_outcome(self, p: _Pass, source: Source, bc_cmd: tuple[float, float], bc_fault: str | None, reason_ac: str,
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

    def _decide_filter(self, p: _Pass, cmd_ac: tuple[float, float] | None, ac_ok: bool, reason_ac: str,
                       fault: str | None) -> tuple[Mode, Source, tuple[float, float], str, Verdicts]:
        """Minimal intervention: the AC's proposal when it is certified; else the recoverable
        command closest to it (:meth:`_filtered`); else ORCA-Drive's command when it is
        recoverable; else the backup. Every applied command is recoverable (or the backup's
        from a certified state), as in the switching mode (``proofs/theorem1.md``)."""
        filtered = None
        if not ac_ok and fault is None and cmd_ac is not None:
            filtered = self._filtered(p, cmd_ac)
        bc_ok, bc_cmd, bc_fault = (False, (0.0, 0.0), None)
        if not ac_ok and filtered is None:
            bc_ok, bc_cmd, bc_fault = self._bc_command(p)
        source = next_source(Mode.AC if (ac_ok or filtered is not None) else Mode.BC, bc_ok,
                             ac_certified=ac_ok, filtered=filtered is not None)
        mode = Mode.AC if source in (Source.AC, Source.FILTERED) else Mode.BC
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

    def _progress_rule(self, p: _Pass, mode: Mode, source: Source, cmd: tuple[float, float],
                       reason: str) -> tuple[Mode, Source, tuple[float, float], str, bool]:
        """Liveness: after ``progress_periods`` slow periods without a speed gain, or while a
        standing vehicle blocks the ego's lane ahead and ORCA-Drive plans another lane
        (:meth:`_blocked_ahead`), ORCA-Drive drives while its command is recoverable and moves
        the ego (else the creep, :meth:`_creep`), until the ego is faster than
        ``resume_speed_mps``. Only a recoverable command replaces another, so the invariant is
        unchanged."""
        v = p.world.ego.speed_mps
        stalled_before = self._stalled  # slow periods without a speed gain before this decision
        # a slow period that does not speed the ego up (whoever drove) counts toward the rule; an
        # AC that accelerates from a low speed is making progress
        slow = v < self.stall_speed_mps and (self._v_prev is None or v < self._v_prev + self.progress_gain_mps)
        self._stalled = self._stalled + 1 if slow else 0
        self._v_prev = v
        if self._progress_hold and v >= self.resume_speed_mps:
            self._progress_hold = False
        assert self.progress_periods is not None
        if source not in (Source.AC, Source.FILTERED):
            # in BC, slow behind a block: the creep, when recoverable, turns the ego out (ORCA-Drive
            # this close tends to steer away from the standing vehicle, back into the blocked lane)
            blocked = self._blocked_ahead(p.world) if v < _CREEP_FIRST_MPS else None
            creep = self._creep(p) if blocked is not None else None
            if creep is None:
                return mode, source, cmd, reason, False
            return self._creep_decision(creep, f"{_blocked_why(blocked)}: ",
                                        f" (instead of {source.value}'s ({cmd[0]:.2f}, {cmd[1]:.3f}))")
        blocked = self._blocked_ahead(p.world)
        if not (self._progress_hold or blocked is not None or stalled_before >= self.progress_periods):
            return mode, source, cmd, reason, False
        why = (_blocked_why(blocked) if blocked is not None
               else f"the ego was slow for {self.progress_periods} periods without speeding up")
        if blocked is not None and v < _CREEP_FIRST_MPS:
            # slow behind a block: turn out by the creep before ORCA-Drive (which, this close,
            # tends to steer away from the standing vehicle and back into the blocked lane)
            creep = self._creep(p)
            if creep is not None:
                return self._creep_decision(creep, f"{why}: ")
        bc_ok, bc_cmd, bc_fault = self._bc_command(p)
        if bc_ok is False and bc_fault is None and not self.bc_filter:
            # ORCA-Drive's steering with the largest recoverable acceleration (e.g. braking while
            # it turns out of a blocked lane beside a slower vehicle)
            low = self._filtered(p, bc_cmd, "bc_filtered")
            if low is not None:
                bc_ok, bc_cmd = "filtered", low
        moves = bc_cmd[0] > 1e-3 or abs(bc_cmd[1]) > 1e-3
        if not (bc_ok in (True, "filtered") and moves and bc_fault is None):
            creep = self._creep(p)
            if creep is None:
                return mode, source, cmd, reason, False
            return self._creep_decision(
                creep, f"{why}, and ORCA-Drive's command ({bc_cmd[0]:.2f}, {bc_cmd[1]:.3f}) does not move it: ")
        self._progress_hold = True
        self._stalled = 0
        if bc_ok == "filtered":
            return (Mode.BC, Source.ORCA_FILTERED, bc_cmd,
                    f"BC (orca-filtered): progress rule: {why}; ORCA-Drive's command is not recoverable, its steering "
                    f"with acceleration {bc_cmd[0]:.2f} ({bc_cmd[0]:.2f}, {bc_cmd[1]:.3f}) moves the ego and is", True)
        return (Mode.BC, Source.ORCA, bc_cmd,
                f"BC (orca-drive): progress rule: {why}, and ORCA-Drive's command ({bc_cmd[0]:.2f}, {bc_cmd[1]:.3f}) "
                f"moves it and is recoverable", True)

    def _creep_decision(self, creep: tuple[tuple[float, float], int], why: str,
                        after: str = "") -> tuple[Mode, Source, tuple[float, float], str, bool]:
        """The progress rule's decision for the creep's ``((accel, steering), lane)``."""
        self._progress_hold = True
        self._stalled = 0
        (a, d), lane = creep
        reason = f"BC (creep): progress rule: {why}creeping toward lane {lane} with ({a:.2f}, {d:.3f}), recoverable"
        return Mode.BC, Source.CREEP, (a, d), reason + after, True

    def _standing_ahead(self, world: WorldState, lane: int) -> bool:
        """A standing or crashed vehicle in ``lane`` within ``block_lookahead_m`` ahead of the ego."""
        ego, w = world.ego, self.spec.lane_width_m
        return any((o.crashed or o.speed_mps < 1.0) and abs(o.y_m - lane * w) < w / 2
                   and 0.0 < o.x_m - ego.x_m < self.block_lookahead_m for o in world.others)

    def _blocked_ahead(self, world: WorldState) -> int | None:
        """The lane ORCA-Drive plans to leave a blocked lane for: a standing or crashed vehicle
        ahead in the ego's lane within ``block_lookahead_m`` while ORCA-Drive's preferred lane
        is another one (``None`` otherwise, or with ``block_lookahead_m = 0``)."""
        if self.block_lookahead_m <= 0.0 or not hasattr(self.baseline, "preferred_lane"):
            return None
        ego = world.ego
        w = self.spec.lane_width_m
        lane = int(round(ego.y_m / w))
        if not self._standing_ahead(world, lane):
            return None
        try:
            plan = int(self.baseline.preferred_lane(world))
        except Exception:  # a BC fault is handled where its command is asked for
            return None
        return plan if plan != lane else None

    def _creep(self, p: _Pass) -> tuple[tuple[float, float], int] | None:
        """The progress rule's way out of a standstill ORCA-Drive does not leave (e.g. close
        behind crashed vehicles, where its constraints leave no velocity): steer toward the
        centre of a lane without a standing vehicle ahead — the current or an adjacent one, the
        target lane first, then the nearest — and move with the largest recoverable
        acceleration up to ``creep_accel_mps2`` (:meth:`_filtered`'s bisection on the same
        reach and spec check; braking is accepted while the ego rolls, its steering acts).
        ``None`` when no such command moves the ego."""
        if self.creep_accel_mps2 <= 0.0:
            return None
        ego = p.world.ego
        w = self.spec.lane_width_m
        lane = int(round(ego.y_m / w))
        target = getattr(getattr(self.baseline, "config", None), "target_lane", None)
        target = TARGET_LANE if target is None else int(target)
        standing = [o for o in p.world.others if (o.crashed or o.speed_mps < 1.0) and o.x_m > ego.x_m]
        # the current lane only while the ego is off its centre (else the creep would go straight)
        lanes = [k for k in (lane - 1, lane, lane + 1)
                 if 0 <= k < self.spec.lanes and not self._standing_ahead(p.world, k)
                 and (k != lane or abs(ego.y_m - k * w) > 0.5)]
        lanes.sort(key=lambda k: (abs(k - target), abs(k * w - ego.y_m), k))
        # the room before a standing vehicle the ego's footprint would run into, straight on
        room = min((o.x_m - o.length_m / 2 - (ego.x_m + ego.length_m / 2) for o in standing
                    if abs(o.y_m - ego.y_m) < 0.5 * (o.width_m + ego.width_m) + 0.5), default=math.inf)
        for k in lanes:
            # head for the lane centre over about two lane widths of travel, or over the room left
            # before a standing vehicle ahead when that is less, steering hard at a standstill (the
            # bicycle turns only while it moves)
            want = math.atan2(k * w - ego.y_m, max(min(2.0 * w, room), 1.0))
            steer = float(
                np.clip(2.0 * (want - ego.heading_rad), -self.limits.steering_max_rad, self.limits.steering_max_rad)
            )
            got = self._filtered(p, (self.creep_accel_mps2, steer), name="creep")
            # it moves the ego: accelerating, or steering while the ego still rolls (braking)
            if got is not None and (got[0] > 1e-3 or ego.speed_mps > _CREEP_ROLLING_MPS):
                return got, k
        return None
