"""The recoverable region phi_rec over a grid of relative states, beside simulated ground truth.

``recoverable_region(region, advanced, points=(gaps, rel_speeds))`` evaluates, at every grid
point (a concrete world state of the :class:`~proofs.cells.Region`'s geometry):

* **computed**: ``s ∈ phi_rec`` by Definition 1, with the monitor's own reachable sets — the
  AC's proposal is safe for one period and recoverable, and the certified backup recovers from
  ``s`` (``RuntimeMonitor.decide`` from BC mode: ``verdicts.in_phi_rec``);
* **simulated**: the ground truth seen in highway-env — one period of the AC's command, then
  the toolkit's BC (ORCA-Drive guarded by the backup) for ``steps`` periods, a leader braking
  (a follower accelerating) as hard as the assumptions allow; recovered when the ego stays in
  phi_safe and is responsible for no collision (the blame rule of ``rta.evaluation``). A state
  outside phi_safe is neither. The computed region also applies the spec's cut-in rule to a
  lane change in front of a follower, which that blame rule does not: its completeness on the
  follower grid measures that difference as much as the sets' over-approximation.

Soundness of the computed region: no computed point fails to recover in simulation (reported
as ``unsound_points``, expected 0). Completeness: the share of simulated-recoverable points
the computed region covers.
"""

from __future__ import annotations

import json
import time
from pathlib import Path
from typing import Any

import numpy as np

from proofs.cells import Cell, Region
from reach.errors import InvalidInputError
from rta.highway.disturbance import Disturbance
from rta.trace import Trace, run_trace

__all__ = ["recoverable_region", "DEFAULT_AC"]

DEFAULT_AC = {
    "leader": {"kind": "constant", "name": "dummy-slow", "accel": 0.5, "steering": 0.0},
    "follower": {"kind": "constant", "name": "lane-change", "accel": 0.5, "steering": 0.06},
}


def _point(args: tuple[dict[str, Any], dict[str, Any], float, float, int]) -> dict[str, Any]:
    from rta.controllers import OrcaDrive
    from rta.monitor import RuntimeMonitor
    from rta.registry import controller_from_spec
    from rta.spec import SafetySpec

    region_d, ac_spec, gap, rel, steps = args
    region = Region.from_dict(region_d)
    w = Cell(0, 0, (gap, gap), (rel, rel)).world(region, gap, rel)
    if not SafetySpec().is_safe(w):
        return {"gap_m": gap, "rel_speed_mps": rel, "in_phi_safe": False, "computed": False, "simulated": False}
    mon = RuntimeMonitor(controller_from_spec(ac_spec), OrcaDrive(), horizon_periods=1)
    d = mon.decide(w)
    computed = bool(d.verdicts.in_phi_rec)
    first = controller_from_spec(ac_spec).command(w)
    worst = -6.0 if region.kind == "leader" else 6.0  # a leader brakes, a follower accelerates, as hard as assumed
    tr = Trace(
        {"kind": "orca-drive"},
        "guarded",
        world=w.to_dict(),
        disturbance=Disturbance(brake_rank=0, brake_start_step=0, brake_steps=400, brake_accel_mps2=worst),
        steps=steps,
        first_command=(float(first[0]), float(first[1])),
        obligation="phi_rec",
    )
    out = run_trace(tr)
    return {"gap_m": gap, "rel_speed_mps": rel, "in_phi_safe": True, "computed": computed, "simulated": out.ok,
            "why": None if out.ok else out.why}


def recoverable_region(
    region: Region,
    advanced: dict[str, Any] | None = None,
    *,
    gaps: int = 13,
    rel_speeds: int = 11,
    steps: int = 24,
    workers: int = 1,
    out_dir: str | Path | None = None,
    progress: bool = True,
) -> dict[str, Any]:
    """Computed phi_rec and simulated recovery over a ``gaps × rel_speeds`` grid of ``region``
    (see the module docstring); writes ``recoverable_<kind>.json`` and ``.png`` to ``out_dir``."""
    from tqdm import tqdm

    if gaps < 2 or rel_speeds < 2 or steps < 1 or workers < 1:
        raise InvalidInputError(
            f"recoverable_region: expected gaps, rel_speeds >= 2, steps, workers >= 1, got {gaps}, {rel_speeds}, "
            f"{steps}, {workers}"
        )
    ac = advanced or DEFAULT_AC[region.kind]
    G = np.linspace(region.gap_m[0], region.gap_m[1], gaps)
    R = np.linspace(region.rel_speed_mps[0], region.rel_speed_mps[1], rel_speeds)
    jobs = [(region.to_dict(), ac, float(g), float(r), steps) for r in R for g in G]
    t0 = time.perf_counter()
    from rta.parallel import run_jobs

    pts: list[dict[str, Any]] = []
    with tqdm(total=len(jobs), desc=f"phi_rec {region.kind}", unit="pt", disable=not progress) as bar:
        for _, pt in run_jobs(_point, jobs, workers=workers):
            pts.append(pt)
            bar.update(1)
    safe = [p for p in pts if p["in_phi_safe"]]
    sim = [p for p in safe if p["simulated"]]
    comp = [p for p in safe if p["computed"]]
    unsound = [p for p in comp if not p["simulated"]]
    res = {
        "region": region.to_dict(),
        "advanced": ac,
        "grid": [gaps, rel_speeds],
        "points": pts,
        "in_phi_safe": len(safe),
        "computed_recoverable": len(comp),
        "simulated_recoverable": len(sim),
        "unsound_points": len(unsound),
        "completeness": (len([p for p in comp if p["simulated"]]) / len(sim)) if sim else None,
        "wall_s": round(time.perf_counter() - t0, 1),
    }
    if out_dir is not None:
        out = Path(out_dir)
        out.mkdir(parents=True, exist_ok=True)
        (out / f"recoverable_{region.kind}.json").write_text(json.dumps(res, indent=1) + "\n")
        _plot(out / f"recoverable_{region.kind}.png", res, G, R)
    return res


def _plot(path: Path, res: dict[str, Any], G: np.ndarray, R: np.ndarray) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.colors import ListedColormap

    kind = res["region"]["kind"]
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.2), sharey=True)
    for ax, key, title in ((axes[0], "computed", "computed phi_rec (Definition 1, reachable sets)"),
                           (axes[1], "simulated", "recovered in highway-env (ground truth)")):
        grid = np.zeros((len(R), len(G)))
        for p in res["points"]:
            i = int(np.argmin(np.abs(G - p["gap_m"])))
            j = int(np.argmin(np.abs(R - p["rel_speed_mps"])))
            grid[j, i] = -1 if not p["in_phi_safe"] else (1 if p[key] else 0)
        dg, dr = (G[1] - G[0]) / 2, (R[1] - R[0]) / 2
        ax.imshow(
            grid,
            origin="lower",
            aspect="auto",
            vmin=-1,
            vmax=1,
            cmap=ListedColormap(["#444444", "#d62728", "#2ca02c"]),
            extent=(G[0] - dg, G[-1] + dg, R[0] - dr, R[-1] + dr),
        )
        ax.set_xlim(G[0] - dg, G[-1] + dg)  # the axes end where the grid does
        ax.set_ylim(R[0] - dr, R[-1] + dr)
        ax.set_title(title, fontsize=9)
        ax.set_xlabel(f"gap to the {kind} (m)")
    axes[0].set_ylabel(f"v_ego - v_{kind} (m/s)")
    from matplotlib.patches import Patch

    axes[1].legend(
        handles=[
            Patch(color="#2ca02c", label="recoverable / recovered"),
            Patch(color="#d62728", label="not"),
            Patch(color="#444444", label="outside phi_safe"),
        ],
        loc="upper right",
        fontsize=7,
        framealpha=0.85,
    )
    comp = res["completeness"]
    ac = res["advanced"]
    ac_name = ac.get("name") or ac.get("path") or ac.get("kind")
    reg = res["region"]
    fig.suptitle(
        f"{kind}, ego at {reg['ego_speed_mps']:.1f} m/s, AC {ac_name}: unsound points {res['unsound_points']}, "
        f"completeness {'n/a' if comp is None else f'{100 * comp:.0f}%'}",
        fontsize=10,
    )
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
