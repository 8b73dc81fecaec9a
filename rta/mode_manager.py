"""The switching automaton of Eq. (1): the only place where control modes are decided.

``CM_{t+Δt} = BC`` if ``CM_t = AC`` and ``R(s_t, AC, kΔt) ⊄ phi_safe`` (or the AC faulted);
``AC`` if ``CM_t = BC`` and ``s_t ∈ phi_rec``; ``CM_t`` otherwise. It is a pure function of
the current mode and the verdicts, given by an explicit transition table.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import Enum

from reach.errors import InvalidInputError

__all__ = ["Mode", "Verdicts", "TRANSITIONS", "next_mode"]


class Mode(str, Enum):
    AC = "AC"
    BC = "BC"


@dataclass(frozen=True)
class Verdicts:
    """What the monitor established at time t.

    Attributes:
        ac_reach_safe: ``R(s_t, AC, kΔt) ⊆ phi_safe`` (with the AC's actual first command).
        in_phi_rec: ``s_t ∈ phi_rec`` (Definition 1, all three conditions).
        ac_fault: the AC raised, returned NaN/inf, left the action space or answered late.
    """

    ac_reach_safe: bool
    in_phi_rec: bool
    ac_fault: bool = False


# (mode, AC reach safe and no fault, in phi_rec) -> next mode
TRANSITIONS: dict[tuple[Mode, bool, bool], Mode] = {
    (Mode.AC, True, True): Mode.AC,
    (Mode.AC, True, False): Mode.AC,
    (Mode.AC, False, True): Mode.BC,
    (Mode.AC, False, False): Mode.BC,
    (Mode.BC, True, True): Mode.AC,
    (Mode.BC, False, True): Mode.BC,  # recoverable, but this AC command is not safe or faulted
    (Mode.BC, True, False): Mode.BC,
    (Mode.BC, False, False): Mode.BC,
}


def next_mode(mode: Mode, verdicts: Verdicts) -> Mode:
    """Eq. (1) by table lookup.

    In BC, a return to AC needs ``s_t ∈ phi_rec`` and, in addition, an AC command that is not a
    fault and whose reach set is safe: Definition 1's condition (1) checked on the command the
    AC actually proposes (a stricter reading than the paper's, never a weaker one).
    """
    if not isinstance(mode, Mode):
        raise InvalidInputError(f"next_mode: expected a Mode, got {mode!r}")
    if not isinstance(verdicts, Verdicts):
        raise InvalidInputError(f"next_mode: expected Verdicts, got {type(verdicts).__name__}")
    ok = bool(verdicts.ac_reach_safe) and not verdicts.ac_fault
    return TRANSITIONS[(mode, ok, bool(verdicts.in_phi_rec))]
