"""Theorem 1's induction step, machine-checked with the SMT solver z3 (see theorem1.md).

Sets and reachability are predicates over an uninterpreted sort of states:

* ``Safe(s)``: ``s ∈ phi_safe``; ``Rec(s)``: ``s ∈ phi_rec``;
* ``StepAC(s, s')``, ``StepBC(s, s')``: ``s'`` is reachable from ``s`` within one period Δt
  under the AC (resp. BC) command;
* ``R(s, AC, Δt) ⊆ phi_safe`` is ``∀s'. StepAC(s, s') → Safe(s')``, and
  ``R(s, AC, 2Δt) ⊆ phi_safe`` adds the AC successors of those (k = 2, the smallest k the
  proof's case (4) needs).

Conditions (1)-(4) and Eq. (1) are axioms; condition (2) (Δt larger than both controllers'
periods) is what makes the command of a period the one of the mode decided at its start —
without it, the previous mode's controller still acts for that period.

The invariant is the paper's, *strengthened* with ``Safe(s)`` in its AC disjunct:
``Safe(s) ∧ (mode = BC ∨ R(s, AC, Δt) ⊆ phi_safe)``. The paper's literal invariant
(``(BC ∧ Safe(s)) ∨ (AC ∧ R(s, AC, Δt) ⊆ phi_safe)``) is not inductive: its case (4) needs
``s_t ∈ phi_safe`` to apply condition (3), which the literal AC disjunct does not carry. The
solver shows both: a proof of the strengthened step, a countermodel of the literal one.

Each of the four conditions is shown necessary by a model the solver finds when that
condition is dropped (for (1): of the base case).

Beside the paper's statement: the theorem **as the monitor runs** (:func:`_model_monitor`,
both interventions: the invariant ``Safe(s) ∧ Cert(s)``, its base case from PO1's two checks,
each premise shown necessary), the **stopped-invariance lemma** over the reals
(:func:`_lemma_stopped`) that makes the backup's finite flowpipe cover ∞, and
:data:`PREMISES`: what discharges each premise and with which kind of evidence.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

__all__ = ["check_theorem1", "Result", "CONDITIONS", "PREMISES"]

CONDITIONS = ("1", "2", "3", "4")


@dataclass(frozen=True)
class Result:
    """One solver query: ``proved`` (the negated goal is unsat) or a countermodel.

    ``status``: what the solver answered for the query behind the claim — ``"unsat"`` (a
    proof), ``"sat"`` (a countermodel, in ``detail``) or ``"unknown"`` (a timeout: neither; a
    necessity claim is never proved by it)."""

    name: str
    proved: bool
    detail: str
    status: str = "unsat"

    def line(self) -> str:
        if not self.proved:
            return f"NOT proved: {self.name}\n  {self.detail}"
        if self.detail:  # a necessity claim, shown by its countermodel
            return f"proved: {self.name}; countermodel without it:\n  {self.detail}"
        return f"proved: {self.name}"


def _vocabulary() -> tuple[Any, ...]:
    """z3, the state sort, the mode datatype, Safe, Rec, StepAC, StepBC and ``ac1`` (R(s, AC, Δt) ⊆ phi_safe)."""
    import z3

    State = z3.DeclareSort("State")
    Mode = z3.Datatype("Mode")
    Mode.declare("AC")
    Mode.declare("BC")
    Mode = Mode.create()
    Safe = z3.Function("Safe", State, z3.BoolSort())
    Rec = z3.Function("Rec", State, z3.BoolSort())
    StepAC = z3.Function("StepAC", State, State, z3.BoolSort())
    StepBC = z3.Function("StepBC", State, State, z3.BoolSort())

    def ac1(s: Any) -> Any:  # R(s, AC, Δt) ⊆ phi_safe (fresh bound variables: no capture)
        x = z3.FreshConst(State, "x")
        return z3.ForAll([x], z3.Implies(StepAC(s, x), Safe(x)))

    return z3, State, Mode, Safe, Rec, StepAC, StepBC, ac1


def _model(conditions: set[str], literal_invariant: bool = False) -> tuple[Any, Any, Any]:
    z3, State, Mode, Safe, Rec, StepAC, StepBC, ac1 = _vocabulary()
    a, b = z3.Consts("a b", State)

    def ac2(s: Any) -> Any:  # R(s, AC, 2Δt) ⊆ phi_safe
        x, y = z3.FreshConst(State, "x"), z3.FreshConst(State, "y")
        return z3.ForAll([x, y], z3.Implies(StepAC(s, x), z3.And(Safe(x), z3.Implies(StepAC(x, y), Safe(y)))))

    def inv(m: Any, s: Any) -> Any:
        if literal_invariant:
            return z3.Or(z3.And(m == Mode.BC, Safe(s)), z3.And(m == Mode.AC, ac1(s)))
        return z3.And(Safe(s), z3.Or(m == Mode.BC, ac1(s)))

    axioms = []
    if "3" in conditions:  # R(phi_safe, BC, ∞) ⊆ phi_safe, as one-step closure
        axioms.append(z3.ForAll([a, b], z3.Implies(z3.And(Safe(a), StepBC(a, b)), Safe(b))))
    if "4" in conditions:  # R(phi_rec, AC, kΔt) ⊆ phi_safe, k = 2 (and phi_rec ⊆ phi_safe)
        axioms.append(z3.ForAll([a], z3.Implies(Rec(a), z3.And(Safe(a), ac2(a)))))

    m, m2 = z3.Consts("m m2", Mode)
    s, s2 = z3.Consts("s s2", State)
    # Eq. (1), with k = 2
    eq1 = m2 == z3.If(z3.And(m == Mode.AC, z3.Not(ac2(s))), Mode.BC, z3.If(z3.And(m == Mode.BC, Rec(s)), Mode.AC, m))
    # condition (2): the period's command is the newly decided mode's; otherwise the old one's
    acting = m2 if "2" in conditions else m
    step = z3.If(acting == Mode.AC, StepAC(s, s2), StepBC(s, s2))
    induction = z3.Implies(z3.And(*axioms, inv(m, s), eq1, step), inv(m2, s2))
    # base case: condition (1) s0 ∈ phi_safe, the system starting in BC
    s0 = z3.Const("s0", State)
    base_premises = [Safe(s0)] if "1" in conditions else []
    base = z3.Implies(
        z3.And(*axioms, *base_premises) if (axioms or base_premises) else z3.BoolVal(True), inv(Mode.BC, s0)
    )
    return z3, induction, base


def _model_k1(pre_decision: bool) -> tuple[Any, Any]:
    """Eq. (1) and condition (4) with ``k = 1``. With ``pre_decision`` the invariant is read
    with the mode *before* the decision at ``s`` (as in the paper's proof); otherwise with the
    mode decided at ``s`` — the one whose controller acts during the coming period."""
    z3, State, Mode, Safe, Rec, StepAC, StepBC, ac1 = _vocabulary()
    a, b = z3.Consts("a b", State)

    def eq1(m: Any, s: Any) -> Any:
        return z3.If(z3.And(m == Mode.AC, z3.Not(ac1(s))), Mode.BC, z3.If(z3.And(m == Mode.BC, Rec(s)), Mode.AC, m))

    def inv(m: Any, s: Any) -> Any:
        return z3.And(Safe(s), z3.Or(m == Mode.BC, ac1(s)))

    axioms = [z3.ForAll([a, b], z3.Implies(z3.And(Safe(a), StepBC(a, b)), Safe(b))),  # (3)
              z3.ForAll([a], z3.Implies(Rec(a), z3.And(Safe(a), ac1(a))))]  # (4), k = 1
    m, s, s2 = z3.Const("m", Mode), z3.Const("s", State), z3.Const("s2", State)
    m2 = eq1(m, s)
    step = z3.If(m2 == Mode.AC, StepAC(s, s2), StepBC(s, s2))  # condition (2)
    if pre_decision:
        goal = z3.Implies(z3.And(*axioms, inv(m, s), step), inv(m2, s2))
    else:
        goal = z3.Implies(z3.And(*axioms, inv(m2, s), step), inv(eq1(m2, s2), s2))
    return z3, goal


def _command_vocabulary(backup_closed: bool) -> tuple[Any, ...]:
    """The command-level vocabulary of the filter-mode and the as-run models: z3, the state
    sort, ``Safe``, ``Cert`` (``R(s, BK, ∞) ⊆ phi_safe``), ``Step(u, s, s')``, the six commands
    (ac, filtered, orca, orca_filtered, creep, backup), ``rec(u, s)`` (every successor in phi_safe with
    Cert) and the axioms: ``Cert ⇒ Safe`` (the flowpipe starts at s) and, with
    ``backup_closed``, the backup's closure."""
    import z3

    State = z3.DeclareSort("State")
    Cmd = z3.DeclareSort("Cmd")
    Safe = z3.Function("Safe", State, z3.BoolSort())
    Cert = z3.Function("Cert", State, z3.BoolSort())
    Step = z3.Function("Step", Cmd, State, State, z3.BoolSort())
    cmds = z3.Consts("ac filtered orca orca_filtered creep backup", Cmd)
    a, b = z3.Consts("a b", State)

    def rec(u: Any, s: Any) -> Any:
        x = z3.FreshConst(State, "x")
        return z3.ForAll([x], z3.Implies(Step(u, s, x), z3.And(Safe(x), Cert(x))))

    axioms = [z3.ForAll([a], z3.Implies(Cert(a), Safe(a)))]
    if backup_closed:
        axioms.append(z3.ForAll([a, b], z3.Implies(z3.And(Cert(a), Step(cmds[5], a, b)), Cert(b))))
    return z3, State, Safe, Cert, Step, cmds, rec, axioms


def _model_filter(check_filtered: bool = True, backup_closed: bool = True) -> tuple[Any, Any]:
    """The monitor's filter mode (minimal intervention) at the level the code implements it.

    ``Cert(s)``: ``R(s, BK, ∞) ⊆ phi_safe``; ``Step(u, s, s')``: ``s'`` reachable within one
    period under command ``u``; ``u`` is *recoverable* at ``s`` when every such ``s'`` is in
    phi_safe with ``Cert(s')``. The applied command is the AC's if recoverable, else the
    filtered one (any command: how close it is to the AC's is irrelevant to safety) if
    recoverable, else ORCA-Drive's if recoverable, else the backup's. Axioms: ``Cert(s) ⇒
    Safe(s)`` and the backup's closure (``Cert(s)`` and a BK step give ``Cert(s')``: the
    backup's flowpipe from its successor lies in its flowpipe from ``s``). Goal:
    ``Cert(s) ∧ Safe(s)`` is inductive. ``check_filtered=False`` applies the filtered command
    without its check; ``backup_closed=False`` drops the closure axiom."""
    z3, State, Safe, Cert, Step, (ac, filt, orca, orca_filt, _creep, bk), recoverable, axioms = _command_vocabulary(
        backup_closed
    )
    s, s2 = z3.Consts("s s2", State)
    filtered_ok = recoverable(filt, s) if check_filtered else z3.BoolVal(True)
    applied = z3.If(recoverable(ac, s), ac, z3.If(filtered_ok, filt, z3.If(recoverable(orca, s), orca,
                                                                     z3.If(recoverable(orca_filt, s), orca_filt, bk))))
    goal = z3.Implies(z3.And(*axioms, Cert(s), Safe(s), Step(applied, s, s2)), z3.And(Cert(s2), Safe(s2)))
    return z3, goal


def _model_monitor(
    intervention: str = "switch",
    *,
    base_cert: bool = True,
    check_orca: bool = True,
    check_creep: bool = True,
    backup_closed: bool = True,
) -> tuple[Any, Any, Any]:
    """Theorem 1 instantiated for the monitor as it runs (``rta.RuntimeMonitor``, k = 1):
    ``(z3, induction, base)``.

    The state of the closed loop is ``(mode, certified flag, s)``. ``rec(u, s)``: every state
    reachable within one period under ``u`` is in phi_safe with ``Cert`` (``R(s, BK, ∞) ⊆
    phi_safe``) — what ``RuntimeMonitor.recoverable`` computes. The AC check ``ac_ok`` is
    ``rec(ac, s)`` (for k = 1 it contains ``R(s, AC, Δt) ⊆ phi_safe``). Switching: Eq. (1)
    with ``s ∈ phi_rec`` read as ``ac_ok`` and (in BC) the certified flag or ``Cert(s)``
    (``_decide_switch``); in the decided BC mode the source table (ORCA-Drive's command if
    recoverable, else its filtered command if recoverable, else the backup). Filter mode: the
    AC's proposal, the filtered one, ORCA-Drive's, the backup (``_decide_filter``). The
    progress rule may replace the decided command, in either mode, by ORCA-Drive's, its
    filtered command or the creep, each only when recoverable (free Booleans: the rule's
    trigger and its order of trying play no part in safety).

    Invariant: ``Safe(s) ∧ Cert(s)`` and, at the decided mode, ``mode = BC ∨ R(s, AC, Δt) ⊆
    phi_safe``. Base case: PO1's two checks at ``s0`` (``base_cert=False`` keeps only the
    paper's ``s0 ∈ phi_safe``). ``check_orca=False`` applies ORCA-Drive's command unchecked,
    ``check_creep=False`` the progress rule's creep;
    ``backup_closed=False`` drops the backup's closure (the stopped-vehicle lemma's
    consequence)."""
    z3, State, Safe, Cert, Step, (ac, filt, orca, orca_filt, creep, bk), rec, axioms = _command_vocabulary(
        backup_closed
    )
    Mode = z3.Datatype("Mode")
    Mode.declare("AC")
    Mode.declare("BC")
    Mode = Mode.create()

    def reach_safe(u: Any, s: Any) -> Any:  # R(s, u, Δt) ⊆ phi_safe
        x = z3.FreshConst(State, "x")
        return z3.ForAll([x], z3.Implies(Step(u, s, x), Safe(x)))

    def decide(m: Any, c: Any, s: Any, progress: Any) -> tuple[Any, Any, Any]:
        """(decided mode, applied command, the certified flag after the decision)."""
        ac_ok = rec(ac, s)
        orca_ok = rec(orca, s) if check_orca else z3.BoolVal(True)
        bc_cmd = z3.If(orca_ok, orca, z3.If(rec(orca_filt, s), orca_filt, bk))
        if intervention == "switch":
            in_rec = z3.And(ac_ok, z3.Or(m == Mode.AC, c, Cert(s)))
            m2 = z3.If(in_rec, Mode.AC, Mode.BC)
            cmd = z3.If(m2 == Mode.AC, ac, bc_cmd)
        else:
            m2 = z3.If(z3.Or(ac_ok, rec(filt, s)), Mode.AC, Mode.BC)
            cmd = z3.If(ac_ok, ac, z3.If(rec(filt, s), filt, bc_cmd))
        # the progress rule may replace the decided command, in either mode, by ORCA-Drive's, its
        # filtered command or the creep, each only when recoverable; which one (and in which order
        # the code tries them) is a free choice, as is the trigger
        w1, w2 = z3.FreshBool("pick_orca"), z3.FreshBool("pick_orca_filtered")
        pick = z3.If(w1, orca, z3.If(w2, orca_filt, creep))
        pick_ok = z3.If(w1, orca_ok, z3.If(w2, rec(orca_filt, s), rec(creep, s) if check_creep else z3.BoolVal(True)))
        swap = z3.And(progress, pick_ok)
        m2, cmd = z3.If(swap, Mode.BC, m2), z3.If(swap, pick, cmd)
        c2 = z3.Or(cmd != bk, c, Cert(s))
        return m2, cmd, c2

    def inv(s: Any) -> Any:
        return z3.And(Safe(s), Cert(s))

    m = z3.Const("m", Mode)
    c, progress, progress2 = z3.Bools("c progress progress2")
    s, s2 = z3.Consts("s s2", State)
    m2, cmd, c2 = decide(m, c, s, progress)
    m3, cmd3, _ = decide(m2, c2, s2, progress2)
    # the decided mode's reading: AC decided at s only with the applied AC command's (the
    # proposal's, or in filter mode the filtered one's) R(s, u, Δt) ⊆ phi_safe checked at s
    induction = z3.Implies(z3.And(*axioms, inv(s), Step(cmd, s, s2)),
                           z3.And(z3.Or(m2 == Mode.BC, reach_safe(cmd, s)), inv(s2),
                                  z3.Or(m3 == Mode.BC, reach_safe(cmd3, s2))))
    s0 = z3.Const("s0", State)
    base_premise = z3.And(Safe(s0), Cert(s0)) if base_cert else Safe(s0)
    m0, cmd0, _ = decide(Mode.BC, z3.BoolVal(False), s0, progress)
    base = z3.Implies(z3.And(*axioms, base_premise), z3.And(inv(s0), z3.Or(m0 == Mode.BC, reach_safe(cmd0, s0))))
    return z3, induction, base


def _lemma_stopped(lower_bound: bool = True, bands_fixed: bool = True) -> tuple[Any, Any]:
    """The stopped-invariance lemma (docs/monitor.md) over the reals: an ego standing still
    (its footprint a fixed box ``[ex0, ex1] × [ey0, ey1]``) and another vehicle ahead or beside
    it (R2 applies) whose predicted occupancy at time ``t`` is ``[xlo(t), ∞) × [ylo(t), yhi(t)]``.
    Premises, as ``proofs.po_stopped`` checks them on the prediction: from the stop ``ts`` on,
    ``xlo(t) >= m`` where ``m`` is the lower of its values at ``ts`` and ``ts + T``
    (``SafetySpec.STANDING_TAIL_S``), and the lateral range stays in ``[b0, b1]``, the hull of
    the ranges at those two times. If the box clearance (the larger of the x and y gaps: the
    separating axes of two boxes) against ``[m, ∞) × [b0, b1]`` is at least ``clr`` — the
    standing-tail check of ``SafetySpec.check`` — then it is at least ``clr`` at every
    ``t >= ts``. ``lower_bound=False`` or ``bands_fixed=False`` drop a premise."""
    import z3

    R = z3.RealSort()
    xlo, ylo, yhi = (z3.Function(n, R, R) for n in ("xlo", "ylo", "yhi"))
    ex0, ex1, ey0, ey1, b0, b1, m, clr, ts, t, t1 = z3.Reals("ex0 ex1 ey0 ey1 b0 b1 m clr ts t t1")

    def gap(x0: Any, y0: Any, y1: Any) -> Any:
        gx = x0 - ex1
        gy = z3.If(y0 - ey1 > ey0 - y1, y0 - ey1, ey0 - y1)
        return z3.If(gx > gy, gx, gy)

    prem = [ex0 < ex1, ey0 < ey1, b0 <= b1, clr >= 0, ts >= 0]
    if lower_bound:
        prem.append(z3.ForAll([t1], z3.Implies(t1 >= ts, xlo(t1) >= m)))
    if bands_fixed:
        prem.append(z3.ForAll([t1], z3.Implies(t1 >= ts, z3.And(b0 <= ylo(t1), yhi(t1) <= b1))))
    goal = z3.Implies(z3.And(*prem, gap(m, b0, b1) >= clr, t >= ts), gap(xlo(t), ylo(t), yhi(t)) >= clr)
    return z3, goal


#: Each premise of the instantiated theorem (:func:`_model_monitor`) and what discharges it:
#: (premise, the function or test, the kind of evidence).
PREMISES: tuple[tuple[str, str, str], ...] = (
    (
        "base case: s0 ∈ phi_safe and R(s0, BK, ∞) ⊆ phi_safe (condition (1) strengthened)",
        "proofs.po1_initial_state.check_po1 (each start's measured-state box) and check_po1_cells (cells of starts)",
        "set-based proof (reachable sets)",
    ),
    (
        "rec(u, s): every state of R(R(s, u, Δt), BK, ∞) in phi_safe",
        "rta.RuntimeMonitor.recoverable at every decision (reach.reach_bicycle + rta.SafetySpec.check)",
        "set-based proof at run time, sound if reach is (tests/reach: containment of ODE solves and highway-env "
        "trajectories, sampled) and the assumptions hold",
    ),
    (
        "the assumptions about other vehicles (rta.Assumptions)",
        "tests/rta/test_conformance.py (highway-env's vehicles in adversarial situations); rta.spec.premises at run "
        "time",
        "measurement (conformance), monitored at run time",
    ),
    (
        "the prediction nests: what a certificate made at t rests on still bounds the others at t + Δt, so Cert "
        "at t is Cert at t + Δt under the later prediction (the induction step's Safe ∧ Cert)",
        "rta.spec.premises.Prior: each decision's occupancies and standing-tail regions intersected with the "
        "certificate in force's, on the sides the model bounds, for the vehicles the premise check (against that "
        "certificate, at the time elapsed) has not reported since; tests/rta/test_never_silent.py",
        "by construction (intersection of two sound predictions), monitored at run time",
    ),
    (
        "Cert(s) ⇒ s ∈ phi_safe",
        "rta.SafetySpec.check checks sub-step 0 (the state set itself)",
        "by construction (unit test)",
    ),
    (
        "backup closure: Cert(s) and a BK step give Cert(s')",
        "BK is a time-invariant state feedback (R(s', BK, ∞) ⊆ R(s, BK, ∞)); the stopped-invariance lemma makes ∞ "
        "finite: _lemma_stopped (z3) and proofs.po_stopped.check_stopped (its premises on the prediction, cells)",
        "z3 proof + set-based check on a time grid",
    ),
    (
        "condition (2): Δt > T_AC, T_BC",
        "proofs.po2_latency.check_po2; the monitor treats a late AC answer as a fault",
        "measurement (decision-time distribution), enforced at run time for the AC",
    ),
    (
        "condition (3) for the composite BC (ORCA-Drive guarded by BK)",
        "at run time by rec(orca, s) / the backup; offline over regions by proofs.po3_bc_invariance (PO3)",
        "set-based proof per cell, or sampled falsification",
    ),
    (
        "condition (4): R(phi_rec, AC, kΔt) ⊆ phi_safe, landing in Cert",
        "at run time by rec(ac, s); offline over regions by proofs.po4_ac_horizon (PO4)",
        "set-based proof per cell, or sampled falsification",
    ),
)


def _prove(z3: Any, goal: Any, name: str, timeout_ms: int = 20_000) -> Result:
    solver = z3.Solver()
    solver.set("timeout", timeout_ms)
    solver.add(z3.Not(goal))
    r = solver.check()
    if r == z3.unsat:
        return Result(name, True, "", "unsat")
    if r == z3.sat:
        return Result(name, False, str(solver.model()), "sat")
    return Result(name, False, f"solver answered {r}", "unknown")


def _necessary(r: Result, yes: str, no: str) -> Result:
    """A necessity claim from the query without the premise: proved only by a countermodel
    (``sat``); a timeout leaves it unproved and says so."""
    if r.status == "sat":
        return Result(yes, True, r.detail, "sat")
    if r.status == "unknown":
        return Result(f"{yes}: NOT shown ({r.detail})", False, r.detail, "unknown")
    return Result(no, False, r.detail, "unsat")


def check_theorem1(timeout_ms: int = 20_000) -> list[Result]:
    """Prove the induction step and the base case with all conditions; then, for each
    condition, show that the theorem fails without it; and that the paper's literal invariant
    is not inductive."""
    out = []
    z3, induction, base = _model(set(CONDITIONS))
    out.append(
        _prove(
            z3, induction, "induction step (invariant strengthened with s ∈ phi_safe), conditions (1)-(4)", timeout_ms
        )
    )
    out.append(_prove(z3, base, "base case: s0 ∈ phi_safe ⇒ invariant at t = 0 (mode BC)", timeout_ms))
    for cond in CONDITIONS:
        rest = set(CONDITIONS) - {cond}
        z3, induction, base = _model(rest)
        goal = base if cond == "1" else induction
        r = _prove(
            z3,
            goal,
            f"without condition ({cond}) the {'base case' if cond == '1' else 'induction step'} holds",
            timeout_ms,
        )
        out.append(
            _necessary(r, f"condition ({cond}) is necessary", f"condition ({cond}) is NOT necessary in this model")
        )
    z3, goal = _model_k1(pre_decision=False)
    out.append(_prove(z3, goal, "with k = 1: the invariant read at the mode decided at s (whose controller acts next) "
                                "is inductive", timeout_ms))
    z3, goal = _model_k1(pre_decision=True)
    r = _prove(z3, goal, "with k = 1 the invariant read at the mode before the decision is inductive", timeout_ms)
    out.append(
        _necessary(
            r,
            "with k = 1 the invariant read at the mode before the decision is not inductive (why the paper "
            "takes k >= 2)",
            "with k = 1 the pre-decision invariant is inductive",
        )
    )
    z3, goal = _model_filter()
    out.append(_prove(z3, goal, "filter mode: the applied command (the AC's, the filtered one, ORCA-Drive's or the "
                                "backup's) keeps s ∈ phi_safe with R(s, BK, ∞) ⊆ phi_safe", timeout_ms))
    z3, goal = _model_filter(check_filtered=False)
    r = _prove(z3, goal, "filter mode with the filtered command applied unchecked keeps the invariant", timeout_ms)
    out.append(_necessary(r, "filter mode: the filtered command's recoverability check is necessary",
                          "filter mode: the filtered command's check is NOT necessary in this model"))
    z3, goal = _model_filter(backup_closed=False)
    r = _prove(z3, goal, "filter mode without the backup's closure keeps the invariant", timeout_ms)
    out.append(
        _necessary(
            r,
            "filter mode: the backup's closure (BK from a certified state stays certified) is necessary",
            "filter mode: the backup's closure is NOT necessary in this model",
        )
    )
    for iv in ("switch", "filter"):
        z3, induction, base = _model_monitor(iv)
        out.append(_prove(z3, induction, f"monitor as it runs ({iv}, k = 1): Safe(s) ∧ Cert(s) is inductive and AC is "
                                         "decided only with the applied R(s, u, Δt) ⊆ phi_safe", timeout_ms))
        out.append(_prove(z3, base, f"monitor as it runs ({iv}): base case from PO1's checks at s0", timeout_ms))
    z3, _, base = _model_monitor("switch", base_cert=False)
    r = _prove(z3, base, "monitor: base case from s0 ∈ phi_safe alone", timeout_ms)
    out.append(_necessary(r, "monitor: the base case needs R(s0, BK, ∞) ⊆ phi_safe (PO1's second check), not s0 ∈ "
                             "phi_safe alone", "monitor: s0 ∈ phi_safe alone is enough"))
    for kw, what in (({"check_orca": False}, "ORCA-Drive's recoverability check"),
                     ({"check_creep": False}, "the progress rule's creep recoverability check"),
                     ({"backup_closed": False}, "the backup's closure (the stopped-invariance lemma)")):
        z3, induction, _ = _model_monitor("switch", **kw)
        r = _prove(z3, induction, f"monitor without {what} keeps the invariant", timeout_ms)
        out.append(_necessary(r, f"monitor: {what} is necessary", f"monitor: {what} is NOT necessary in this model"))
    z3, goal = _lemma_stopped()
    out.append(
        _prove(
            z3,
            goal,
            "stopped-invariance lemma: a standing ego clear of every later occupancy at its stop stays clear",
            timeout_ms,
        )
    )
    for kw, what in (({"lower_bound": False}, "the lower x bound after the stop"),
                     ({"bands_fixed": False}, "the lane band")):
        z3, goal = _lemma_stopped(**kw)
        r = _prove(z3, goal, f"the lemma without {what}", timeout_ms)
        out.append(_necessary(r, f"stopped-invariance lemma: {what} is necessary",
                              f"stopped-invariance lemma: {what} is NOT necessary"))
    z3, induction, _ = _model(set(CONDITIONS), literal_invariant=True)
    r = _prove(z3, induction, "the paper's literal invariant is inductive", timeout_ms)
    out.append(_necessary(r, "the paper's literal invariant is not inductive (strengthening needed)",
                          "the paper's literal invariant is inductive"))
    return out
