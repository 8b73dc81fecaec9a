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
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

__all__ = ["check_theorem1", "Result", "CONDITIONS"]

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
    base = z3.Implies(z3.And(*axioms, *base_premises) if (axioms or base_premises) else z3.BoolVal(True), inv(Mode.BC, s0))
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
    import z3

    State = z3.DeclareSort("State")
    Cmd = z3.DeclareSort("Cmd")
    Safe = z3.Function("Safe", State, z3.BoolSort())
    Cert = z3.Function("Cert", State, z3.BoolSort())
    Step = z3.Function("Step", Cmd, State, State, z3.BoolSort())
    ac, filt, orca, orca_filt, bk = z3.Consts("ac filtered orca orca_filtered backup", Cmd)
    a, b = z3.Consts("a b", State)

    def recoverable(u: Any, s: Any) -> Any:
        x = z3.FreshConst(State, "x")
        return z3.ForAll([x], z3.Implies(Step(u, s, x), z3.And(Safe(x), Cert(x))))

    axioms = [z3.ForAll([a], z3.Implies(Cert(a), Safe(a)))]
    if backup_closed:
        axioms.append(z3.ForAll([a, b], z3.Implies(z3.And(Cert(a), Step(bk, a, b)), Cert(b))))
    s, s2 = z3.Consts("s s2", State)
    filtered_ok = recoverable(filt, s) if check_filtered else z3.BoolVal(True)
    applied = z3.If(recoverable(ac, s), ac, z3.If(filtered_ok, filt, z3.If(recoverable(orca, s), orca,
                                                                     z3.If(recoverable(orca_filt, s), orca_filt, bk))))
    goal = z3.Implies(z3.And(*axioms, Cert(s), Safe(s), Step(applied, s, s2)), z3.And(Cert(s2), Safe(s2)))
    return z3, goal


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
    out.append(_prove(z3, induction, "induction step (invariant strengthened with s ∈ phi_safe), conditions (1)-(4)", timeout_ms))
    out.append(_prove(z3, base, "base case: s0 ∈ phi_safe ⇒ invariant at t = 0 (mode BC)", timeout_ms))
    for cond in CONDITIONS:
        rest = set(CONDITIONS) - {cond}
        z3, induction, base = _model(rest)
        goal = base if cond == "1" else induction
        r = _prove(z3, goal, f"without condition ({cond}) the {'base case' if cond == '1' else 'induction step'} holds", timeout_ms)
        out.append(_necessary(r, f"condition ({cond}) is necessary", f"condition ({cond}) is NOT necessary in this model"))
    z3, goal = _model_k1(pre_decision=False)
    out.append(_prove(z3, goal, "with k = 1: the invariant read at the mode decided at s (whose controller acts next) "
                                "is inductive", timeout_ms))
    z3, goal = _model_k1(pre_decision=True)
    r = _prove(z3, goal, "with k = 1 the invariant read at the mode before the decision is inductive", timeout_ms)
    out.append(_necessary(r, "with k = 1 the invariant read at the mode before the decision is not inductive (why the paper "
                             "takes k >= 2)", "with k = 1 the pre-decision invariant is inductive"))
    z3, goal = _model_filter()
    out.append(_prove(z3, goal, "filter mode: the applied command (the AC's, the filtered one, ORCA-Drive's or the "
                                "backup's) keeps s ∈ phi_safe with R(s, BK, ∞) ⊆ phi_safe", timeout_ms))
    z3, goal = _model_filter(check_filtered=False)
    r = _prove(z3, goal, "filter mode with the filtered command applied unchecked keeps the invariant", timeout_ms)
    out.append(_necessary(r, "filter mode: the filtered command's recoverability check is necessary",
                          "filter mode: the filtered command's check is NOT necessary in this model"))
    z3, goal = _model_filter(backup_closed=False)
    r = _prove(z3, goal, "filter mode without the backup's closure keeps the invariant", timeout_ms)
    out.append(_necessary(r, "filter mode: the backup's closure (BK from a certified state stays certified) is necessary",
                          "filter mode: the backup's closure is NOT necessary in this model"))
    z3, induction, _ = _model(set(CONDITIONS), literal_invariant=True)
    r = _prove(z3, induction, "the paper's literal invariant is inductive", timeout_ms)
    out.append(_necessary(r, "the paper's literal invariant is not inductive (strengthening needed)",
                          "the paper's literal invariant is inductive"))
    return out
