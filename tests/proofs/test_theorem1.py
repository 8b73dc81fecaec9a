"""Theorem 1's induction step is proved by z3, and each condition is necessary."""

from __future__ import annotations

import pytest

z3 = pytest.importorskip("z3")

from proofs.theorem1 import check_theorem1  # noqa: E402


@pytest.fixture(scope="module")
def results():
    return check_theorem1()


def test_induction_step_and_base_case_are_proved(results) -> None:
    assert results[0].proved and "induction step" in results[0].name
    assert results[1].proved and "base case" in results[1].name


@pytest.mark.parametrize("cond", ["1", "2", "3", "4"])
def test_each_condition_is_necessary(results, cond: str) -> None:
    r = next(r for r in results if f"condition ({cond})" in r.name)
    assert r.proved and "necessary" in r.name and r.detail  # a countermodel was found


def test_the_literal_invariant_is_not_inductive(results) -> None:
    r = results[-1]
    assert r.proved and "not inductive" in r.name and r.detail and r.status == "sat"


def test_the_filter_mode_keeps_the_invariant(results) -> None:
    """The monitor's filter mode: proved with the filtered command checked; a countermodel when
    it is applied unchecked, and when the backup's closure is dropped."""
    main = next(r for r in results if r.name.startswith("filter mode: the applied command"))
    assert main.proved and not main.detail
    for what in (
        "recoverability check is necessary",
        "closure (BK from a certified state stays certified) is necessary",
    ):
        r = next(r for r in results if what in r.name)
        assert r.proved and r.detail  # a countermodel was found


def test_a_solver_timeout_proves_nothing() -> None:
    """With a 1 ms budget the solver answers unknown: no necessity claim may stand on that."""
    results = check_theorem1(timeout_ms=1)
    assert any(r.status == "unknown" for r in results)  # the budget does cut the solver short
    for r in results:
        if r.status == "unknown":
            assert not r.proved, r.name
        if r.proved and r.detail:  # a necessity claim: only a countermodel shows it
            assert r.status == "sat" and "solver answered" not in r.detail, r.name


def test_cli_exit_status(capsys) -> None:
    from simplex_drive.cli import main

    assert main(["prove", "theorem1"]) == 0
    out = capsys.readouterr().out
    assert out.count("proved:") >= 2 and "countermodel" in out


def test_horizon_one_is_enough_when_the_decided_mode_acts(results) -> None:
    """The Simplex rows of Table I run with k = 1: the invariant read at the decided mode is
    inductive; read at the mode before the decision (the paper's reading) it is not."""
    decided = next(r for r in results if r.name.startswith("with k = 1: the invariant read at the mode decided"))
    assert decided.proved and not decided.detail
    pre = next(r for r in results if "before the decision" in r.name)
    assert pre.proved and "not inductive" in pre.name and pre.detail


def test_the_theorem_as_the_monitor_runs(results) -> None:
    """The instantiated theorem (both interventions): induction and base case proved; the base
    case needs PO1's backup check, ORCA-Drive's check and the backup's closure are necessary."""
    for iv in ("switch", "filter"):
        ind = next(r for r in results if r.name.startswith(f"monitor as it runs ({iv}, k = 1)"))
        base = next(r for r in results if r.name.startswith(f"monitor as it runs ({iv}): base case"))
        assert ind.proved and ind.status == "unsat" and base.proved and base.status == "unsat"
    for what in ("the base case needs R(s0, BK, ∞)", "ORCA-Drive's recoverability check is necessary",
                 "the backup's closure (the stopped-invariance lemma) is necessary"):
        r = next(r for r in results if what in r.name)
        assert r.proved and r.status == "sat" and r.detail, r.name


def test_the_stopped_invariance_lemma(results) -> None:
    lemma = next(r for r in results if r.name.startswith("stopped-invariance lemma: a standing ego"))
    assert lemma.proved and lemma.status == "unsat"
    for what in ("the lower x bound after the stop is necessary", "the lane band is necessary"):
        r = next(r for r in results if what in r.name)
        assert r.proved and r.status == "sat", r.name


def test_every_premise_names_what_discharges_it(capsys) -> None:
    from proofs.theorem1 import PREMISES
    from simplex_drive.cli import main

    assert len(PREMISES) >= 8 and all(by and kind for _, by, kind in PREMISES)
    assert main(["prove", "theorem1"]) == 0
    out = capsys.readouterr().out
    assert out.count("evidence:") == len(PREMISES) and "measurement" in out and "set-based proof" in out
