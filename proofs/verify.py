"""Offline verification: the proof obligations PO1-PO4 for a controller, with a report.

``verify(controller, obligations, regions, out_dir, ...)`` checks each obligation and writes
``report.json``, ``report.md``, one PNG map per (obligation, region) with the proven /
falsified / open cells, and every counterexample as a trace file under ``traces/``
(replay: ``simplex-drive replay traces/<file>.json``). PO3 treats the controller as the BC
(guarded by the certified backup unless ``guarded=False``), PO4 as the AC (horizon ``k``).
Cells are independent: ``workers > 1`` sweeps them on a process pool, ``backend="ray"`` as
Ray tasks.
"""

from __future__ import annotations

import json
import time
from collections import Counter
from pathlib import Path
from typing import Any

from proofs.cells import Cell, Region
from reach.errors import InvalidInputError

__all__ = ["verify", "controller_spec_from_name", "DEFAULT_REGIONS", "OBLIGATIONS"]

OBLIGATIONS = ("PO1", "PO2", "PO3", "PO4", "LEMMA")

#: what kind of evidence each obligation's "holds" / "proven" is
EVIDENCE = {
    "PO1": "set-based proof (reachable sets): each start's measured-state box, and cells of starts",
    "PO2": "measurement on this machine (decision-time distribution), not a bound",
    "PO3": "set-based proof per proven cell (reachable sets); sampled falsification (highway-env) per falsified cell",
    "PO4": "set-based proof per proven cell (reachable sets); sampled falsification (highway-env) per falsified cell",
    "LEMMA": "z3 proof of the lemma (simplex-drive prove theorem1) + set-based check of its premises on the "
    "prediction, "
    "over cells, on a time grid",
}

DEFAULT_REGIONS: tuple[Region, ...] = (
    Region(kind="leader", gap_m=(0.0, 60.0, 12), rel_speed_mps=(-10.0, 15.0, 10)),
    Region(kind="follower", gap_m=(0.0, 40.0, 8), rel_speed_mps=(-10.0, 10.0, 8)),
    # the coordinates the grids above fix (ego heading and lateral offset, the other's lateral
    # offset), covered as ranges by every cell of a coarser grid
    Region(kind="leader", gap_m=(0.0, 60.0, 6), rel_speed_mps=(-10.0, 15.0, 5), ego_heading_rad=(-0.05, 0.05),
           ego_offset_m=(-0.4, 0.4), other_offset_m=(-0.5, 0.5)),
)

def controller_spec_from_name(name: str) -> dict[str, Any]:
    """A controller spec from a CLI name (:func:`rta.registry.spec_from_name`): one of
    ``orca-drive``, ``ppo``, ``dummy-slow``, ``dummy-aggressive``, ``toward-nearest``, or
    ``module:attr`` (a controller or a factory)."""
    from rta.registry import spec_from_name

    return spec_from_name(name, "verify")


def _cell_job(job: tuple[str, dict[str, Any], dict[str, Any], int, dict[str, Any]]) -> dict[str, Any]:
    po, region_d, cell_d, seed, opts = job
    from proofs import po3_bc_invariance as po3
    from proofs import po4_ac_horizon as po4

    region = Region.from_dict(region_d)
    cell = Cell(cell_d["i"], cell_d["j"], tuple(cell_d["gap_m"]), tuple(cell_d["rel_speed_mps"]))
    spec = opts["controller"]
    t0 = time.perf_counter()
    try:
        if po == "PO3":
            ok, detail = po3.prove_cell(cell, region, spec, opts["guarded"])
            trace = (
                None
                if ok
                else po3.falsify_cell(
                    cell, region, spec, opts["guarded"], samples=opts["samples"], seed=seed, premise=opts["premise"]
                )
            )
        else:
            ok, detail = po4.prove_cell(cell, region, spec, opts["horizon"])
            trace = (
                None
                if ok
                else po4.falsify_cell(cell, region, spec, opts["horizon"], samples=opts["samples"], seed=seed)
            )
        status = "proven" if ok else ("falsified" if trace is not None else "open")
    except Exception as exc:  # a cell whose check raised (the controller crashed): an error, with the message
        status, detail, trace = "error", f"check raised {type(exc).__name__}: {exc}", None
    rests_on = None
    if status == "proven" and po == "PO3":
        rests_on = "controller" if detail.startswith("rests on the controller") else "backup"
    return cell.record(po, region_d, status, detail, rests_on=rests_on,
                       trace=None if trace is None else json.loads(trace.to_json()),
                       seconds=round(time.perf_counter() - t0, 3))


def _sweep(jobs: list[Any], workers: int, backend: str, progress: bool) -> list[dict[str, Any]]:
    from tqdm import tqdm

    from rta.parallel import run_jobs

    out = []
    with tqdm(total=len(jobs), desc="cells", unit="cell", disable=not progress) as bar:
        for _, r in run_jobs(_cell_job, jobs, workers=workers, backend=backend):
            out.append(r)
            bar.update(1)
    return sorted(out, key=lambda r: (r["obligation"], json.dumps(r["region"], sort_keys=True), r["i"], r["j"]))


def verify(
    controller: str | dict[str, Any],
    obligations: tuple[str, ...] | str = "all",
    regions: list[Region] | None = None,
    out_dir: str | Path = "out/verify",
    *,
    workers: int = 1,
    backend: str = "local",
    guarded: bool = True,
    horizon_periods: int = 1,
    samples: int = 4,
    seed: int = 0,
    po1_seeds: int = 10,
    premise: str = "certified",
    progress: bool = True,
) -> dict[str, Any]:
    """Check the obligations and write the report (see the module docstring)."""
    spec = controller_spec_from_name(controller) if isinstance(controller, str) else dict(controller)
    obs = OBLIGATIONS if obligations == "all" else tuple(obligations)
    bad = [o for o in obs if o not in OBLIGATIONS]
    if bad or not obs:
        raise InvalidInputError(f"verify: expected obligations among {list(OBLIGATIONS)} or 'all', got {obligations!r}")
    if premise not in ("certified", "phi_safe"):
        raise InvalidInputError(f"verify: expected premise 'certified' or 'phi_safe', got {premise!r}")
    if horizon_periods < 1 or samples < 0 or workers < 1:
        raise InvalidInputError(
            f"verify: expected horizon >= 1, samples >= 0, workers >= 1, got {horizon_periods}, {samples}, {workers}"
        )
    from rta.registry import controller_from_spec

    controller_from_spec(spec)  # fail early on a bad controller
    regs = list(regions) if regions is not None else list(DEFAULT_REGIONS)
    out = Path(out_dir)
    (out / "traces").mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    report: dict[str, Any] = {"controller": spec, "obligations": list(obs), "guarded": guarded, "premise": premise,
                              "horizon_periods": horizon_periods,
                              "samples_per_cell": samples, "workers": workers, "backend": backend,
                              "regions": [r.to_dict() for r in regs], "results": {}}
    if "PO1" in obs:
        from proofs.po1_initial_state import check_po1, check_po1_cells

        r1 = check_po1(seeds=range(po1_seeds))
        c1 = check_po1_cells(regs, samples=min(samples, 2), seed=seed)
        n1 = Counter(c["status"] for c in c1)
        report["results"]["PO1"] = {
            "holds": r1.holds,
            "checked": len(r1.checked),
            "counterexamples": r1.counterexamples,
            "cells": len(c1),
            "proven": n1.get("proven", 0),
            "falsified": n1.get("falsified", 0),
            "open": n1.get("open", 0),
            "evidence": EVIDENCE["PO1"],
            "per_region": _per_region(c1, regs),
        }
        report.setdefault("po1_cells", c1)
    if "PO2" in obs:
        from proofs.po2_latency import check_po2

        r2 = check_po2(advanced=controller_from_spec(spec), episodes=1, steps=20)
        report["results"]["PO2"] = {**r2.to_dict(), "evidence": EVIDENCE["PO2"]}
    if "LEMMA" in obs:
        from proofs.po_stopped import check_stopped
        from proofs.theorem1 import _lemma_stopped, _prove

        rl = check_stopped()
        try:
            z3m, goal = _lemma_stopped()
            z = _prove(z3m, goal, "stopped-invariance lemma")
            z3_status = z.status
        except ImportError:
            z3_status = "not run (z3-solver missing: the 'proofs' extra)"
        report["results"]["LEMMA"] = {**rl.to_dict(), "z3": z3_status, "holds": rl.holds and z3_status == "unsat",
                                      "evidence": EVIDENCE["LEMMA"]}
    jobs: list[Any] = []
    opts = {"controller": spec, "guarded": guarded, "horizon": horizon_periods, "samples": samples, "premise": premise}
    for po in ("PO3", "PO4"):
        if po not in obs:
            continue
        for reg in regs:
            for cl in reg.cells():
                jobs.append(
                    (
                        po,
                        reg.to_dict(),
                        {"i": cl.i, "j": cl.j, "gap_m": cl.gap_m, "rel_speed_mps": cl.rel_speed_mps},
                        seed,
                        opts,
                    )
                )
    cells: list[dict[str, Any]] = _sweep(jobs, workers, backend, progress) if jobs else []
    n_tr = 0
    for c in cells:
        if c["trace"] is not None:
            name = f"{c['obligation']}_{c['region']['kind']}_{c['i']}_{c['j']}.json"
            (out / "traces" / name).write_text(json.dumps(c["trace"]) + "\n")
            c["trace_file"] = f"traces/{name}"
            n_tr += 1
    for po in ("PO3", "PO4"):
        if po in obs:
            mine = [c for c in cells if c["obligation"] == po]
            counts = Counter(c["status"] for c in mine)
            errors = [c for c in mine if c["status"] == "error"]
            report["results"][po] = {
                "cells": len(mine),
                "proven": counts.get("proven", 0),
                "falsified": counts.get("falsified", 0),
                "open": counts.get("open", 0),
                "error": len(errors),
                "first_error": errors[0]["detail"] if errors else None,
                "holds": counts.get("proven", 0) == len(mine),
                "per_region": {},
            }
            report["results"][po]["per_region"] = _per_region(mine, regs)
            report["results"][po]["evidence"] = EVIDENCE[po]
            if po == "PO3":
                report["results"][po]["rests_on"] = dict(Counter(c["rests_on"] for c in mine if c["rests_on"]))
    report["cells"] = cells
    report["counterexample_traces"] = n_tr
    report["wall_s"] = round(time.perf_counter() - t0, 1)
    (out / "report.json").write_text(json.dumps(report, indent=1) + "\n")
    _maps(out, report, regs)
    _write_md(out, report)
    return report


def _region_name(reg: Region) -> str:
    fixed = any(r != (0.0, 0.0) for r in (reg.ego_heading_rad, reg.ego_offset_m, reg.other_offset_m))
    return f"{reg.kind} (off-centre)" if fixed else reg.kind


def _same(region_d: dict[str, Any], reg: Region) -> bool:
    """A cell's region (a dict, from this run or read back from JSON) is ``reg``."""
    return json.dumps(region_d, sort_keys=True) == json.dumps(reg.to_dict(), sort_keys=True)


def _per_region(cells: list[dict[str, Any]], regs: list[Region]) -> dict[str, dict[str, int]]:
    out: dict[str, dict[str, int]] = {}
    for reg in regs:
        rc = Counter(c["status"] for c in cells if _same(c["region"], reg))
        name = _region_name(reg)
        while name in out:
            name += "'"
        out[name] = dict(rc)
    return out


def _write_md(out: Path, rep: dict[str, Any]) -> None:
    ctrl = rep["controller"]
    title = ctrl.get("path") or ctrl.get("name") or ctrl.get("kind")
    lines = [
        f"# Verification report: {title}",
        "",
        f"Controller spec: `{json.dumps(ctrl)}`",
        "",
        f"Obligations {', '.join(rep['obligations'])}; PO3 BC "
        f"{'guarded by the certified backup' if rep['guarded'] else 'unguarded'}, "
        f"premise {rep['premise']}; "
        f"PO4 horizon k = {rep['horizon_periods']}; {rep['samples_per_cell']} random samples per cell besides corners "
        "and centre; "
        f"{rep['workers']} worker(s), backend {rep['backend']}; {rep['wall_s']} s.",
        "",
    ]
    res = rep["results"]
    if "PO1" in res:
        r = res["PO1"]
        lines.append(
            f"* **PO1** s0 in phi_safe and R(s0, BK, inf) in phi_safe (the base case): "
            f"{'holds' if r['holds'] else 'FAILS'} on {r['checked']} scenario starts "
            f"({len(r['counterexamples'])} counterexamples); cells of starts: {r['proven']} of {r['cells']} proven, "
            f"{r['falsified']} with a start outside the base case, {r['open']} open. Evidence: {r['evidence']}"
        )
    if "PO2" in res:
        r = res["PO2"]
        lines.append(
            f"* **PO2** dt > T_AC, T_BC: {'holds' if r['holds'] else 'FAILS'} as measured (ms: "
            + ", ".join(
                f"{k} median {v['median']:.1f} / p99 {v['p99']:.1f} / max {v['max']:.1f} over {v.get('n', '?')}"
                for k, v in r["measured_ms"].items()
            )
            + f"). Evidence: {r['evidence']}"
        )
    if "LEMMA" in res:
        r = res["LEMMA"]
        lines.append(
            f"* **LEMMA** stopped invariance: {'holds' if r['holds'] else 'FAILS'} — z3 {r['z3']}; its premises on the "
            f"prediction over {r['cells']} cells: {len(r['violations'])} violations. Evidence: {r['evidence']}"
        )
        for v in r["violations"][:5]:
            lines.append(f"  * violated: {v}")
    for po in ("PO3", "PO4"):
        if po in res:
            r = res[po]
            lines.append(
                f"* **{po}**: {r['cells']} cells — {r['proven']} proven "
                f"({100 * r['proven'] / max(r['cells'], 1):.0f}%), "
                f"{r['falsified']} falsified, {r['open']} open, {r.get('error', 0)} errors; by region: "
                + "; ".join(f"{k}: {dict(v)}" for k, v in r["per_region"].items())
                + f". Evidence: {r['evidence']}"
            )
            if r.get("rests_on"):
                lines.append(
                    f"  * proven cells' certificates rest on: {r['rests_on']} (controller: its own command set is "
                    "recoverable over the cell; backup: the guard's fallback)"
                )
            if r.get("error"):
                lines.append(
                    f"  * **ERROR**: the check raised in {r['error']} cells (the controller, not the obligation); "
                    f"the first: {r['first_error']}"
                )
    lines += ["", "Maps: " + ", ".join(f"`{p.name}`" for p in sorted(out.glob("map_*.png"))), ""]
    fals = [c for c in rep["cells"] if c["status"] == "falsified"]
    if fals:
        lines += ["## Counterexamples (replay with `simplex-drive replay FILE`)", ""]
        for c in fals[:30]:
            seen = (c.get("trace") or {}).get("violation") or "?"
            lines.append(
                f"* {c['obligation']} {c['region']['kind']} gap {c['gap_m']} m, rel. speed {c['rel_speed_mps']} m/s: "
                f"{seen} — replay: `simplex-drive replay {out / c['trace_file']}`"
            )
    opened = [c for c in rep["cells"] if c["status"] == "open"]
    if opened:
        lines += ["", "## Open cells: the check that did not prove them", ""]
        for c in opened[:30]:
            lines.append(
                f"* {c['obligation']} {c['region']['kind']} gap {c['gap_m']} m, rel. speed {c['rel_speed_mps']} m/s: "
                f"{c['detail']}"
            )
        if len(opened) > 30:
            lines.append(f"* ... {len(opened) - 30} more in report.json")
    (out / "report.md").write_text("\n".join(lines) + "\n")


def _maps(out: Path, rep: dict[str, Any], regs: list[Region]) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np
    from matplotlib.colors import ListedColormap

    code = {"proven": 2, "open": 1, "falsified": 0, "error": 1}
    po1 = rep.get("po1_cells", [])
    for po in ("PO1", "PO3", "PO4"):
        if po not in rep["results"]:
            continue
        seen: set[str] = set()
        for reg in regs:
            slug = _region_name(reg).replace(" (off-centre)", "-off-centre")
            while slug in seen:
                slug += "-2"
            seen.add(slug)
            pool = po1 if po == "PO1" else rep["cells"]
            mine = [c for c in pool if c["obligation"] == po and _same(c["region"], reg)]
            if not mine:
                continue
            grid = np.full((int(reg.rel_speed_mps[2]), int(reg.gap_m[2])), np.nan)
            for c in mine:
                grid[c["j"], c["i"]] = code[c["status"]]
            fig, ax = plt.subplots(figsize=(6.5, 4.2))
            ax.imshow(grid, origin="lower", aspect="auto", vmin=0, vmax=2,
                      cmap=ListedColormap(["#d62728", "#bbbbbb", "#2ca02c"]),
                      extent=(reg.gap_m[0], reg.gap_m[1], reg.rel_speed_mps[0], reg.rel_speed_mps[1]))
            ax.set_xlabel(f"gap to the {reg.kind} (m)")
            ax.set_ylabel(f"v_ego - v_{reg.kind} (m/s)")
            counts = Counter(c["status"] for c in mine)
            ax.set_title(f"{po}, {_region_name(reg)}: green proven {counts.get('proven', 0)}, red falsified "
                         f"{counts.get('falsified', 0)}, grey open {counts.get('open', 0)}", fontsize=9)
            from matplotlib.patches import Patch

            ax.legend(handles=[Patch(color="#2ca02c", label="proven"), Patch(color="#d62728", label="falsified"),
                               Patch(color="#bbbbbb", label="open")], loc="upper right", fontsize=7, framealpha=0.85)
            fig.tight_layout()
            fig.savefig(out / f"map_{po}_{slug}.png", dpi=110)
            plt.close(fig)
