"""PO4 — Theorem 1's condition (4): ``R(phi_rec, AC, kΔt) ⊆ phi_safe``, cell by cell.

For each cell of a :class:`~proofs.cells.Region` and an AC with a sound ``command_set``:

* **proven** when ``R(cell, AC, kΔt) ⊆ phi_safe`` by reachable sets over the cell's whole
  world set — every period's inputs are the AC's ``command_set`` over the world set predicted
  for that period (the ego's reachable box, the other vehicle's box under the assumptions) —
  and the set it lands in is certified (``R(R(cell, AC, kΔt), BK, ∞) ⊆ phi_safe``, the
  ``Cert`` of Theorem 1 as the monitor runs), which covers ``cell ∩ phi_rec`` a fortiori;
* **falsified** when a sampled state of the cell that the monitor puts in phi_rec (Definition 1,
  computed with the monitor's own reachable sets) leaves phi_safe, or collides and is
  responsible, within ``k`` periods of the AC alone in highway-env (the other vehicle braking
  as hard as the assumptions allow, or cruising): a :class:`~rta.trace.Trace`;
* **open** otherwise. A black-box AC (its bound the actuator box) leaves most cells open.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from proofs.cells import Cell, Region
from proofs.po3_bc_invariance import BEHAVIOURS
from rta.highway.disturbance import Disturbance
from rta.trace import Trace, run_trace, with_violation

__all__ = ["prove_cell", "falsify_cell"]


def prove_cell(cell: Cell, region: Region, controller_spec: dict[str, Any], horizon_periods: int) -> tuple[bool, str]:
    """Proven when ``R(cell, AC, kΔt) ⊆ phi_safe`` and the set it lands in is certified,
    ``R(R(cell, AC, kΔt), BK, ∞) ⊆ phi_safe`` (the set Theorem 1's invariant needs as the
    monitor runs: ``Cert``): one flowpipe, the AC's ``command_set`` for ``k`` periods, then the
    backup until it stands, checked with its standing tail."""
    from rta.certify import Certifier
    from rta.registry import controller_from_spec

    ac = controller_from_spec(controller_spec)
    cert = Certifier()
    ws = cell.world_set(region)
    k = horizon_periods
    try:
        fp = cert.ac_certificate_flowpipe(ws, ac, k)
    except Exception as exc:  # the AC's bound failed: not provable
        return False, f"command_set failed: {type(exc).__name__}: {exc}"
    stopped = cert.stopped(fp)
    v = cert.spec.check(fp, ws, cert.assumptions, standing_tail=stopped)
    m = fp.substeps * k  # the sub-step that ends the AC's k periods
    if v.ok and stopped:
        return True, f"R(cell, AC, {k}dt) in phi_safe and lands in the certified set (R(., BK, inf) in phi_safe)"
    if v.violation is not None and v.violation.step <= m:
        return False, f"R(cell, AC, {k}dt) leaves phi_safe: {v.describe()}"
    why = v.describe() if v.violation is not None else "the backup did not stop within its horizon"
    return False, f"R(cell, AC, {k}dt) in phi_safe but not certified: R(., BK, inf) leaves phi_safe: {why}"


def falsify_cell(cell: Cell, region: Region, controller_spec: dict[str, Any], horizon_periods: int, *,
                 samples: int = 4, seed: int = 0) -> Trace | None:
    from rta.controllers import OrcaDrive
    from rta.monitor import RuntimeMonitor
    from rta.registry import controller_from_spec
    from rta.spec import SafetySpec

    spec = SafetySpec()
    rng = np.random.default_rng([seed, 4, cell.i, cell.j])
    for w in cell.samples(region, samples, rng):
        if not spec.is_safe(w):
            continue
        mon = RuntimeMonitor(controller_from_spec(controller_spec), OrcaDrive(), horizon_periods=horizon_periods)
        if not mon.decide(w).verdicts.in_phi_rec:
            continue  # not in phi_rec: outside PO4's premise
        for beh in BEHAVIOURS:
            tr = Trace(
                controller_spec,
                "alone",
                world=w.to_dict(),
                disturbance=Disturbance(**beh),
                steps=horizon_periods,
                obligation="PO4",
            )
            out = run_trace(tr)
            if out.error is not None:
                raise out.error  # a controller that raises is an error of the cell, not a counterexample
            if not out.ok:
                return with_violation(tr, out)
    return None
