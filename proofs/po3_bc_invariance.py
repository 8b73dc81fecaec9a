"""PO3 — Theorem 1's condition (3): ``R(phi_safe, BC, ∞) ⊆ phi_safe``, cell by cell.

For each cell of a :class:`~proofs.cells.Region`:

* **proven** when the BC is *guarded* (the toolkit's BC: the baseline applied only when its
  command is recoverable, the certified backup BK otherwise — the monitor in BC mode) and
  ``R(cell, BK, ∞) ⊆ phi_safe`` holds by reachable sets over the cell's whole world set
  (``Certifier.recoverable``): by the stopped-invariance lemma of docs/monitor.md the
  guarded BC then keeps every state of the cell in phi_safe for ever, under the assumptions.
  The controller is read as well: when its ``command_set`` over the cell is recoverable the
  cell's certificate *rests on the controller*, otherwise *on the backup* (the report says
  which, per cell). An unguarded BC (a user's controller on its own) is a black box: its cells
  can be falsified or left open, not proven;
* **falsified** when a sampled state of the cell that satisfies the premise leaves phi_safe,
  or collides and is responsible, in highway-env under the BC with the other vehicle braking
  as hard as the assumptions allow (or cruising) — a :class:`~rta.trace.Trace`;
* **open** otherwise (reported as open).

The premise. Read literally (``premise="phi_safe"``), condition (3) asks every state of
phi_safe — a per-state set: on the road, no overlap, the clearance — to stay safe under the
BC; a state 10 m behind a leader closing at 10 m/s is in phi_safe and no controller saves it
when the leader brakes, so the literal condition is false for every BC (the literal run shows
it). The set the toolkit's BC keeps invariant is ``phi_inv = {s ∈ phi_safe : R(s, BK, ∞) ⊆
phi_safe}`` (docs/monitor.md): the default premise ``"certified"`` samples only states of
phi_inv (certified with the monitor's own reachable sets at the point), so a falsified cell is
a state the monitor would trust and the BC loses.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from proofs.cells import Cell, Region
from rta.highway.disturbance import Disturbance
from rta.trace import Trace, run_trace, with_violation

__all__ = ["prove_cell", "falsify_cell", "BEHAVIOURS"]

# the other vehicle's behaviours used to falsify: hard braking to a stop, cruising (its IDM),
# and full acceleration (the worst case of a follower) — all inside the assumptions
BEHAVIOURS: tuple[dict[str, Any], ...] = (
    {"brake_rank": 0, "brake_start_step": 0, "brake_steps": 400, "brake_accel_mps2": -6.0},
    {},
    {"brake_rank": 0, "brake_start_step": 0, "brake_steps": 400, "brake_accel_mps2": 6.0},
)


def prove_cell(cell: Cell, region: Region, controller_spec: dict[str, Any], guarded: bool) -> tuple[bool, str]:
    """Proven for the guarded BC when ``R(cell, BK, ∞) ⊆ phi_safe`` (the guard's fallback).
    The controller is read too: its ``command_set`` over the cell, then BK, is checked the same
    way — when that holds the certificate *rests on the controller* (the guard never overrides
    it in the cell), otherwise *on the backup* (the guard overrides it where its command is not
    recoverable). The detail starts with which one, and says why the controller's part failed."""
    if not guarded:
        return False, "unguarded BC: a black box (invariance under it alone for ever has no reachable-set proof)"
    from rta.certify import Certifier
    from rta.registry import controller_from_spec

    cert = Certifier()
    ws = cell.world_set(region)
    ok, v, fp = cert.recoverable(ws, None)
    if not ok:
        return False, v.describe() if v.violation else "backup set did not stop within its horizon"
    backup = f"R(cell, BK, inf) in phi_safe ({len(fp.step_sets)} sub-steps, stopped)"
    own = _controller_part(cert, ws, controller_from_spec(controller_spec))
    if own is None:
        return True, f"rests on the controller: its command set over the cell, then BK, stays in phi_safe; {backup}"
    return True, f"rests on the backup: {backup}; the controller alone not shown ({own})"


def _controller_part(cert: Any, ws: Any, bc: Any) -> str | None:
    """``None`` when ``R(R(cell, BC's command_set, Δt), BK, ∞) ⊆ phi_safe``; else why not."""
    from reach import Interval

    if not hasattr(bc, "command_set"):
        return "no command_set: a black box"
    try:
        U = bc.command_set(ws)
        U = Interval(np.asarray(U.lower, dtype=float), np.asarray(U.upper, dtype=float))
    except Exception as exc:
        return f"command_set raised {type(exc).__name__}: {exc}"
    fp = cert.recovery_flowpipe_from(ws.ego_set, U)
    stopped = cert.stopped(fp)
    v = cert.spec.check(fp, ws, cert.assumptions, standing_tail=stopped)
    if v.ok and stopped:
        return None
    box = f"command set a [{U.lower[0]:.2f}, {U.upper[0]:.2f}] m/s², steering [{U.lower[1]:.3f}, {U.upper[1]:.3f}] rad"
    return f"{box}: " + (v.describe() if v.violation else "the backup did not stop within its horizon")


def in_premise(w: Any, premise: str) -> bool:
    from rta.certify import Certifier

    cert = Certifier()
    if not cert.spec.is_safe(w):
        return False
    if premise == "phi_safe":
        return True
    return bool(cert.recoverable(cert.world_set(w), None)[0])


def falsify_cell(cell: Cell, region: Region, controller_spec: dict[str, Any], guarded: bool, *,
                 samples: int = 4, steps: int = 24, seed: int = 0, premise: str = "certified") -> Trace | None:
    if premise not in ("certified", "phi_safe"):
        raise ValueError(f"falsify_cell: expected premise 'certified' or 'phi_safe', got {premise!r}")
    rng = np.random.default_rng([seed, cell.i, cell.j])
    for w in cell.samples(region, samples, rng):
        if not in_premise(w, premise):
            continue  # outside PO3's premise
        for beh in BEHAVIOURS:
            tr = Trace(controller_spec, "guarded" if guarded else "alone", world=w.to_dict(),
                       disturbance=Disturbance(**beh), steps=steps, obligation="PO3")
            out = run_trace(tr)
            if out.error is not None:
                raise out.error  # a controller that raises is an error of the cell, not a counterexample
            if not out.ok:
                return with_violation(tr, out)
    return None
