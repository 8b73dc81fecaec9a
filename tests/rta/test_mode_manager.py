"""The transition table of Eq. (1), exhaustively."""

from __future__ import annotations

import itertools

import pytest

from reach.errors import InvalidInputError
from rta.mode_manager import TRANSITIONS, Mode, Verdicts, next_mode


def eq1(mode: Mode, reach_safe: bool, in_rec: bool, fault: bool) -> Mode:
    """Eq. (1) written independently of the table."""
    ok = reach_safe and not fault
    if mode is Mode.AC:
        return Mode.AC if ok else Mode.BC
    return Mode.AC if (in_rec and ok) else Mode.BC


@pytest.mark.parametrize(
    "mode,reach_safe,in_rec,fault", list(itertools.product(list(Mode), [True, False], [True, False], [True, False]))
)
def test_every_transition(mode: Mode, reach_safe: bool, in_rec: bool, fault: bool) -> None:
    assert next_mode(mode, Verdicts(reach_safe, in_rec, fault)) is eq1(mode, reach_safe, in_rec, fault)


def test_table_is_total() -> None:
    assert set(TRANSITIONS) == set(itertools.product(list(Mode), [True, False], [True, False]))


def test_ac_never_left_without_a_failed_check() -> None:
    assert next_mode(Mode.AC, Verdicts(True, False)) is Mode.AC
    assert next_mode(Mode.AC, Verdicts(False, True)) is Mode.BC
    assert next_mode(Mode.AC, Verdicts(True, True, ac_fault=True)) is Mode.BC


def test_bad_input() -> None:
    with pytest.raises(InvalidInputError, match="expected a Mode"):
        next_mode("AC", Verdicts(True, True))  # type: ignore[arg-type]
