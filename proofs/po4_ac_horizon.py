"""PO4 — Theorem 1's condition (4): ``R(phi_rec, AC, kΔt) ⊆ phi_safe``, cell by cell.

For each cell of a :class:`~proofs.cells.Region` and an AC with a sound ``command_set``:

* **proven** when ``R(cell, AC, kΔt) ⊆ phi_safe`` by reachable sets over the cell's whole
  world set — every period's inputs are the AC's ``command_set`` over the world set predicted
  for that period (the ego's reachable box, the other vehicle's box under the assumptions) —
  which covers ``cell ∩ phi_rec`` a fortiori;
* **falsified** when a sampled state of the cell that the monitor puts in phi_rec (Definition 1,
  computed with the monitor's own reachable sets) leaves phi_safe, or collides and is
  responsible, within ``k`` periods of the AC alone in highway-env (the other vehicle braking
  as hard as the assumptions allow, or cruising): a :class:`~proofs.cells.ControllerTrace`;
* **open** otherwise. A black-box AC (its bound the actuator box) leaves most cells open.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from proofs.cells import Cell, ControllerTrace, Region, run_controller_trace
from proofs.po3_bc_invariance import BEHAVIOURS

__all__ = ["prove_cell", "falsify_cell"]


def prove_cell(cell: Cell, region: Region, controller_spec: dict[str, Any], horizon_periods: int) -> tuple[bool, str]:
    from reach import Interval, Zonotope, reach_bicycle
    from rta.controllers import OrcaDrive
    from rta.monitor import RuntimeMonitor
    from rta.registry import controller_from_spec
    from rta.world import WorldSet

    ac = controller_from_spec(controller_spec)
    mon = RuntimeMonitor(ac, OrcaDrive(), horizon_periods=horizon_periods)
    ws = cell.world_set(region)
    counter = {"k": 0}

    def inputs(S: Zonotope) -> Any:
        k = counter["k"]
        counter["k"] += 1
        h = S.interval_hull()
        others = ws.other_sets if getattr(ac, "command_set_ignores_world", False) or k == 0 \
            else mon.predicted_other_sets(ws, k * mon.backup.period_s)
        return ac.command_set(WorldSet(ws.nominal, Interval(h.lower, h.upper), others))

    try:
        fp = reach_bicycle(ws.ego_set, inputs, horizon_periods, params=mon.params)
    except Exception as exc:  # the AC's bound failed: not provable
        return False, f"command_set failed: {type(exc).__name__}: {exc}"
    v = mon.spec.check(fp, ws, mon.assumptions)
    return (True, f"R(cell, AC, {horizon_periods}dt) in phi_safe") if v.ok else (False, v.describe())


def falsify_cell(cell: Cell, region: Region, controller_spec: dict[str, Any], horizon_periods: int, *,
                 samples: int = 4, seed: int = 0) -> ControllerTrace | None:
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
            tr = ControllerTrace(w.to_dict(), controller_spec, False, dict(beh), horizon_periods, "PO4")
            if not run_controller_trace(tr).safe:
                return tr
    return None
