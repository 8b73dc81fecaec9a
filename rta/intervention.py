"""How the monitor intervenes (:data:`rta.monitor.INTERVENTIONS`), given the AC's verdicts of
one decision: the paper's switching (:func:`decide_switch`: Eq. (1)'s mode by
:func:`~rta.mode_manager.next_mode`, then the source in that mode) or minimal intervention
(:func:`decide_filter`: the AC's proposal when certified, else the recoverable command closest
to it, else ORCA-Drive's when recoverable, else the backup). Both return ``(mode, source,
command, reason, verdicts)``; ``mon`` is the deciding :class:`~rta.monitor.RuntimeMonitor` (its
mode, its certificate flag, its BC command and filter).
"""

from __future__ import annotations

from typing import Any

from rta.decision import DecisionPass
from rta.mode_manager import Mode, Source, Verdicts, mode_of, next_mode, next_source

__all__ = ["decide_switch", "decide_filter", "bc_outcome"]


def decide_switch(mon: Any, p: DecisionPass, cmd_ac: tuple[float, float] | None, ac_ok: bool, reason_ac: str,
                  fault: str | None) -> tuple[Mode, Source, tuple[float, float], str, Verdicts]:
    """The paper's switching: Eq. (1)'s mode (:func:`next_mode`), then the source in that
    mode (:func:`next_source`)."""
    in_rec = False
    if mon.mode is Mode.BC and ac_ok:
        if mon.certified:
            # Definition 1 (2) holds by the invariant: the previous applied command was
            # certified recoverable, and its flowpipe contains BK from this state
            in_rec = True
        else:
            in_rec = mon.backup_certified_now(p)
            if not in_rec:
                vb = p.sets["backup_from_state_verdict"]
                reason_ac = ("AC check passed but s not in phi_rec: R(s, BK, inf) leaves phi_safe: "
                             + (vb.describe() if vb.violation else "backup does not stop within its horizon"))
    elif mon.mode is Mode.AC:
        in_rec = ac_ok
    verdicts = Verdicts(ac_reach_safe=ac_ok, in_phi_rec=in_rec, ac_fault=fault is not None)
    mode = next_mode(mon.mode, verdicts)
    if mode is Mode.AC:
        assert cmd_ac is not None  # AC mode needs a certified proposal (TRANSITIONS)
        return mode, next_source(mode, None), cmd_ac, reason_ac, verdicts
    bc_ok, bc_cmd, bc_fault = mon.bc_command(p)
    source = next_source(mode, bc_ok)
    cmd, reason = bc_outcome(mon, p, source, bc_cmd, bc_fault, reason_ac, "ORCA-Drive's command not recoverable",
                             "in BC, s not in phi_rec")
    return mode, source, cmd, reason, verdicts


def bc_outcome(mon: Any, p: DecisionPass, source: Source, bc_cmd: tuple[float, float], bc_fault: str | None,
               reason_ac: str, backup_why: str, default: str) -> tuple[tuple[float, float], str]:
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
    cmd = bc_cmd if source in (Source.ORCA, Source.ORCA_FILTERED) else mon.backup.command(p.world)
    return cmd, f"BC ({source.value}): " + (reason_ac or default)


def decide_filter(mon: Any, p: DecisionPass, cmd_ac: tuple[float, float] | None, ac_ok: bool, reason_ac: str,
                  fault: str | None) -> tuple[Mode, Source, tuple[float, float], str, Verdicts]:
    """Minimal intervention: the AC's proposal when it is certified; else the recoverable
    command closest to it (``mon.filtered``); else ORCA-Drive's command when it is
    recoverable; else the backup. Every applied command is recoverable (or the backup's
    from a certified state), as in the switching mode (``proofs/theorem1.md``)."""
    filtered = None
    if not ac_ok and fault is None and cmd_ac is not None:
        filtered = mon.filtered(p, cmd_ac)
    bc_ok, bc_cmd, bc_fault = (False, (0.0, 0.0), None)
    if not ac_ok and filtered is None:
        bc_ok, bc_cmd, bc_fault = mon.bc_command(p)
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
    cmd, reason = bc_outcome(
        mon,
        p,
        source,
        bc_cmd,
        bc_fault,
        reason_ac,
        "no filtered command and ORCA-Drive's command not recoverable",
        "no recoverable AC command",
    )
    return mode, source, cmd, reason, verdicts
