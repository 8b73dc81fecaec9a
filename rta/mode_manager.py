"""The switching automaton of Eq. (1): the only place where control modes are decided.

``CM_{t+Δt} = BC`` if ``CM_t = AC`` and ``R(s_t, AC, kΔt) ⊄ phi_safe`` (or the AC faulted);
``AC`` if ``CM_t = BC`` and ``s_t ∈ phi_rec``; ``CM_t`` otherwise. It is a pure function of
the current mode and the verdicts, given by an explicit transition table.

Which command is applied in the mode decided is a second table, :data:`SOURCES`
(:func:`next_source`): in AC mode the AC's certified proposal; in BC mode ORCA-Drive's
command when it is recoverable, else (the guard's filter) its steering with the largest
recoverable acceleration, else the backup's. The filter mode of the monitor adds the AC's
filtered command (its steering, a lower acceleration that is recoverable) before them. The
progress rule (:mod:`rta.progress`, liveness) reads the same table: in BC its verdict is
ORCA-Drive's command (recoverable), its filtered one, or the creep. Each source's mode is
:data:`MODE_OF`.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import Enum

from reach.errors import InvalidInputError

__all__ = ["Mode", "Source", "Verdicts", "TRANSITIONS", "SOURCES", "MODE_OF", "next_mode", "next_source", "mode_of"]


class Mode(str, Enum):
    AC = "AC"
    BC = "BC"


class Source(str, Enum):
    """Who produced the applied command."""

    AC = "ac"
    FILTERED = "ac-filtered"
    ORCA = "orca-drive"
    ORCA_FILTERED = "orca-filtered"
    CREEP = "creep"  # the progress rule's way out of a standstill (rta.progress.ProgressRule)
    BACKUP = "backup"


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


# (mode decided, AC proposal certified, filtered command found, ORCA-Drive's command recoverable
# — True, False, or "filtered": its steering with a lower acceleration is; "creep": the progress
# rule's creep is) -> source; None: that verdict is not computed in this row (it cannot change
# the source)
SOURCES: dict[tuple[Mode, bool | None, bool | None, bool | str | None], Source] = {
    (Mode.AC, True, None, None): Source.AC,  # switching: AC mode applies the certified proposal
    (Mode.AC, True, False, None): Source.AC,  # filter: the proposal itself is certified
    (Mode.AC, False, True, None): Source.FILTERED,  # filter: the closest recoverable command
    (Mode.BC, None, None, True): Source.ORCA,
    (Mode.BC, None, None, "filtered"): Source.ORCA_FILTERED,
    (Mode.BC, None, None, False): Source.BACKUP,
    (Mode.BC, None, None, "creep"): Source.CREEP,  # the progress rule: its creep is recoverable
}

#: the mode of each source: the AC's own and filtered commands are AC mode, the rest BC
MODE_OF: dict[Source, Mode] = {
    Source.AC: Mode.AC,
    Source.FILTERED: Mode.AC,
    Source.ORCA: Mode.BC,
    Source.ORCA_FILTERED: Mode.BC,
    Source.CREEP: Mode.BC,
    Source.BACKUP: Mode.BC,
}


def mode_of(source: Source) -> Mode:
    """The mode a source drives in (:data:`MODE_OF`)."""
    if not isinstance(source, Source):
        raise InvalidInputError(f"mode_of: expected a Source, got {source!r}")
    return MODE_OF[source]


def next_source(mode: Mode, bc_recoverable: bool | str | None, *, ac_certified: bool | None = None,
                filtered: bool | None = None) -> Source:
    """The source of the applied command by table lookup (:data:`SOURCES`). Switching mode:
    ``next_source(mode, bc_recoverable)`` (``bc_recoverable`` is not computed in AC mode);
    filter mode passes ``ac_certified`` and ``filtered`` as well."""
    if not isinstance(mode, Mode):
        raise InvalidInputError(f"next_source: expected a Mode, got {mode!r}")
    if mode is Mode.AC:
        key = (
            mode,
            True if ac_certified is None else bool(ac_certified),
            None if filtered is None else bool(filtered),
            None,
        )
    else:
        if bc_recoverable is None:
            raise InvalidInputError("next_source: in BC mode, expected whether ORCA-Drive's command is recoverable")
        key = (mode, None, None,
               bc_recoverable if bc_recoverable in ("filtered", "creep") else bool(bc_recoverable))
    if key not in SOURCES:
        raise InvalidInputError(f"next_source: no source for {key!r}")
    return SOURCES[key]
