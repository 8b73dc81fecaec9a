"""PO1 — Theorem 1's condition (1): ``s0 ∈ phi_safe``, for a scenario's initial states.

For each (density, seed) of the Table II scenario, the initial world is checked with the
spec's own rules (``SafetySpec.initial_state_ok``: phi_safe and the RSS gap to every leader)
and with the certified backup (``R(s0, BK, ∞) ⊆ phi_safe`` by reachable sets, so that the
monitor's invariant holds from the first decision). The result is a certificate listing what
was checked, or the counterexamples, each replayable with ``rta.make_env(density, seed)``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from rta.highway.adapter import world_from_env

__all__ = ["PO1Result", "check_po1"]


@dataclass
class PO1Result:
    holds: bool
    checked: list[dict[str, Any]] = field(default_factory=list)
    counterexamples: list[dict[str, Any]] = field(default_factory=list)

    def to_dict(self) -> dict[str, Any]:
        return {"obligation": "PO1 s0 in phi_safe", "holds": self.holds, "checked": self.checked,
                "counterexamples": self.counterexamples}


def check_po1(densities: tuple[float, ...] = (1.0, 1.5, 2.0), seeds: range = range(50), spec: Any = None) -> PO1Result:
    from rta.controllers import DUMMY_SLOW, OrcaDrive
    from rta.highway import make_env
    from rta.monitor import RuntimeMonitor
    from rta.spec import SafetySpec

    spec = spec or SafetySpec()
    mon = RuntimeMonitor(DUMMY_SLOW, OrcaDrive(), spec=spec)
    res = PO1Result(holds=True)
    for d in densities:
        for s in seeds:
            env = make_env(d, seed=s)
            w = world_from_env(env)
            v = spec.initial_state_ok(w)
            ok_b, vb, _ = mon.recoverable(mon.world_set(w), None)
            rec = {"density": d, "seed": s, "phi_safe_and_rss": v.ok, "backup_recoverable": ok_b}
            res.checked.append(rec)
            if not (v.ok and ok_b):
                res.holds = False
                res.counterexamples.append({**rec, "why": (v.describe() if not v.ok else vb.describe()),
                                            "replay": f"rta.make_env({d}, seed={s})", "world": w.to_dict()})
            env.close()
    return res
