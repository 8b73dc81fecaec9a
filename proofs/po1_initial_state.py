"""PO1 — Theorem 1's condition (1): ``s0 ∈ phi_safe``, for a scenario's initial states.

For each (density, seed) of the Table II scenario, the initial world is checked with the
spec's own rules (``SafetySpec.initial_state_ok``: phi_safe and the RSS gap to every leader)
and with the certified backup (``R(s0, BK, ∞) ⊆ phi_safe`` by reachable sets, so that the
monitor's invariant holds from the first decision). The result is a certificate listing what
was checked, or the counterexamples, each replayable with ``rta.make_env(density, seed)``.

Over the scenario's seeds this holds **by construction**: the scenario repairs each start
(``rta.highway.scenario``: vehicles too close are moved away) with the same two checks PO1 then
makes, so :func:`check_po1` confirms the repair ran — it is not independent evidence about
highway-env's spawn. :func:`check_po1_cells` is the set-based form over regions of starts that
no repair touched.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from rta.highway.adapter import world_from_env

__all__ = ["PO1Result", "check_po1", "check_po1_cells"]


@dataclass
class PO1Result:
    holds: bool
    checked: list[dict[str, Any]] = field(default_factory=list)
    counterexamples: list[dict[str, Any]] = field(default_factory=list)

    def to_dict(self) -> dict[str, Any]:
        return {"obligation": "PO1 s0 in phi_safe", "holds": self.holds,
                "note": "by construction over the scenario's seeds: the scenario repairs each start with the same "
                        "checks (initial_state_ok and the backup's recoverability)", "checked": self.checked,
                "counterexamples": self.counterexamples}


def check_po1(densities: tuple[float, ...] = (1.0, 1.5, 2.0), seeds: range = range(50), spec: Any = None) -> PO1Result:
    from rta.certify import Certifier
    from rta.highway import make_env
    from rta.spec import SafetySpec

    spec = spec or SafetySpec()
    cert = Certifier(spec=spec)
    res = PO1Result(holds=True)
    for d in densities:
        for s in seeds:
            env = make_env(d, seed=s)
            w = world_from_env(env)
            v = spec.initial_state_ok(w)
            ok_b, vb, _ = cert.recoverable(cert.world_set(w), None)
            rec = {"density": d, "seed": s, "phi_safe_and_rss": v.ok, "backup_recoverable": ok_b}
            res.checked.append(rec)
            if not (v.ok and ok_b):
                res.holds = False
                res.counterexamples.append({**rec, "why": (v.describe() if not v.ok else vb.describe()),
                                            "replay": f"rta.make_env({d}, seed={s})", "world": w.to_dict()})
            env.close()
    return res


def check_po1_cells(regions: list[Any] | None = None, *, samples: int = 2, seed: int = 0) -> list[dict[str, Any]]:
    """PO1 over cells of starts (sets, like PO3's): a cell is *proven* when every start in it
    satisfies the base case of Theorem 1 as the monitor runs — ``s0 ∈ phi_safe`` and
    ``R(s0, BK, ∞) ⊆ phi_safe`` over the cell's whole world set (one reachable-set check);
    *falsified* when a sampled start of the cell fails ``SafetySpec.initial_state_ok`` or the
    backup's check at its own point (such starts are outside the theorem: the scenario's
    ``safe_initial_state`` rejects them); *open* otherwise. One dict per cell."""
    import numpy as np

    from proofs.cells import Region
    from rta.certify import Certifier

    regs = list(regions) if regions is not None else [Region(kind="leader"), Region(kind="follower")]
    cert = Certifier()
    out = []
    for reg in regs:
        for cell in reg.cells():
            ok, v, _ = cert.recoverable(cell.world_set(reg), None)
            status, detail = (
                ("proven", "s0 in phi_safe and R(s0, BK, inf) in phi_safe over the cell") if ok else ("open", "")
            )
            if not ok:
                detail = f"not shown over the cell: {v.describe() if v.violation else 'the backup did not stop'}"
                rng = np.random.default_rng([seed, 1, cell.i, cell.j])
                for w in cell.samples(reg, samples, rng):
                    vi = cert.spec.initial_state_ok(w)
                    okb, vb, _ = cert.recoverable(cert.world_set(w), None)
                    if not (vi.ok and okb):
                        status = "falsified"
                        detail = (
                            f"a start outside the base case: gap {w.others[0].x_m - w.ego.x_m - w.ego.length_m:.2f} m, "
                            f"v_ego {w.ego.speed_mps:.2f}, v_other {w.others[0].speed_mps:.2f} m/s: "
                            + (vi.describe() if not vi.ok else vb.describe())
                        )
                        break
            out.append(cell.record("PO1", reg.to_dict(), status, detail))
    return out
