"""What one decision of the monitor is made of: the AC's :class:`Proposal`, the
:class:`Evidence` (the reachable sets and verdicts behind it), the working state of a decision
(:class:`DecisionPass`) and the :class:`Decision` itself."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from reach import Flowpipe
from rta.mode_manager import Mode, Verdicts
from rta.spec import Verdict, premises
from rta.spec.prediction import PredictionContext
from rta.world import WorldSet, WorldState

__all__ = ["Proposal", "Evidence", "DecisionPass", "Decision", "Reason", "REASON_CHECKS", "reason_of", "EVIDENCE_KEYS"]

#: what decided a decision (:attr:`Reason.check`)
REASON_CHECKS = ("ac", "ac-fault", "ac-horizon", "ac-recovery", "phi-rec", "progress")


@dataclass(frozen=True)
class Proposal:
    """What the AC proposes for one decision: a command ``(accel_mps2, steering_rad)``, or a
    fault that says what came instead (``command`` then ``None``, or the offending values)."""

    command: tuple[float, float] | None
    fault: str | None = None


#: the evidence's flowpipe and verdict fields, by the names Decision.flowpipes / checks use
EVIDENCE_KEYS = ("ac_horizon", "ac_recovery", "filtered", "bc_recovery", "bc_filtered", "creep", "backup_from_state")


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
        return {k: getattr(self, k) for k in EVIDENCE_KEYS if getattr(self, k) is not None}

    @property
    def checks(self) -> dict[str, Verdict]:
        """The computed verdicts by name (a fresh dict)."""
        return {k: getattr(self, k + "_verdict") for k in EVIDENCE_KEYS if getattr(self, k + "_verdict") is not None}


class DecisionPass:
    """One decision's working state: the world set, the prediction context shared by every
    spec check and every ``command_set`` of this decision, and the evidence as it is gathered."""

    __slots__ = ("world", "ws", "context", "sets")

    def __init__(self, world: WorldState, ws: WorldSet, context: PredictionContext) -> None:
        self.world = world
        self.ws = ws
        self.context = context
        self.sets: dict[str, Any] = {}

    def add(self, name: str, fp: Flowpipe | None, verdict: Verdict | None) -> None:
        if fp is not None:
            self.sets[name] = fp
        if verdict is not None:
            self.sets[name + "_verdict"] = verdict

    def evidence(self) -> Evidence:
        return Evidence(**self.sets)


@dataclass(frozen=True)
class Reason:
    """Why a decision went as it did, as data (``Decision.reason`` is its English, with the
    figures).

    Attributes:
        check: what decided (:data:`REASON_CHECKS`): ``"ac"`` the AC's proposal passed its
            checks (and, in BC, s is in phi_rec); ``"ac-fault"`` the AC faulted (raised, a bad
            value, late, its ``command_set`` failed); ``"ac-horizon"`` ``R(s, AC, kΔt)`` leaves
            phi_safe; ``"ac-recovery"`` the proposal is not recoverable; ``"phi-rec"`` the AC's
            checks passed in BC but ``R(s, BK, ∞)`` leaves phi_safe; ``"progress"`` the progress
            rule made the BC drive.
        kind: the failed check's violation (``"clearance"``, ``"cut-in"``, ``"off-road"``,
            ``"standing"``), ``"no-stop"`` (the backup did not stop within its horizon) or ``None``.
        vehicle: the vehicle of the violation (index into ``world.others``; -1 the road).
        time_s: its time after the decision.
    """

    check: str
    kind: str | None = None
    vehicle: int | None = None
    time_s: float | None = None

    @property
    def label(self) -> str:
        """``check`` and ``kind`` without figures (``"ac-recovery: clearance"``), for counting."""
        return self.check if self.kind is None else f"{self.check}: {self.kind}"


def _failed(check: str, v: Verdict | None) -> Reason:
    if v is None or v.violation is None:
        return Reason(check, "no-stop")
    return Reason(check, v.violation.kind, v.violation.vehicle, float(v.violation.time_s))


def reason_of(verdicts: Verdicts, fault: str | None, evidence: Evidence, progress_rule: bool) -> Reason:
    """The :class:`Reason` of a decision from its verdicts, the AC's fault, its evidence and
    whether the progress rule drove."""
    if progress_rule:
        return Reason("progress")
    if fault is not None:
        return Reason("ac-fault")
    for name in ("ac_horizon", "ac_recovery"):
        v = getattr(evidence, name + "_verdict")
        if v is not None and not v.ok:
            return _failed(name.replace("_", "-"), v)
    if verdicts.ac_reach_safe and not verdicts.in_phi_rec:
        return _failed("phi-rec", evidence.backup_from_state_verdict)
    return Reason("ac")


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
        why: ``reason`` as data (:class:`Reason`: the check that decided, the violation's kind,
            vehicle and time).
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
    why: Reason = field(default_factory=lambda: Reason("ac"))

    @property
    def flowpipes(self) -> dict[str, Flowpipe]:
        return self.evidence.flowpipes

    @property
    def checks(self) -> dict[str, Verdict]:
        return self.evidence.checks
