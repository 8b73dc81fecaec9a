"""Offline verification: the proof obligations PO1-PO4 for a controller, with a report.

``verify(controller, obligations, regions, out_dir, ...)`` checks each obligation and writes
``report.json``, ``report.md``, one PNG map per (obligation, region) with the proven /
falsified / open cells, and every counterexample as a trace file under ``traces/``
(replay: ``simplex-drive replay traces/<file>.json``). PO3 treats the controller as the BC
(guarded by the certified backup unless ``guarded=False``), PO4 as the AC (horizon ``k``).
Cells are independent: ``workers > 1`` sweeps them on a process pool, ``backend="ray"`` as
Ray tasks.

Every cell PO3 or PO4 *proves* is also sampled in highway-env (:mod:`proofs.cell_samples`):
its corners, centre and ``proven_samples`` random points, each under the other vehicle's
behaviours of the declared model (hard braking from t = 0 and delayed, a stop in a queue, a
lane change, acceleration to the speed cap), the ego driven as the obligation's proof closes
the loop. The report gives, per proven cell, how many samples it ran and passed. A failed
sample turns the cell into an ``error`` whose trace is written under ``traces/``
(``<PO>_<region>_<i>_<j>_sample.json``), and ``verify`` raises
:class:`proofs.cell_samples.ProvenCellFalsifiedError` naming the cells, after writing the report
(``simplex-drive verify`` then exits non-zero). ``proven_samples=None`` reads
``SIMPLEX_DRIVE_PROVEN_SAMPLES`` (a number, or ``off``), else
:data:`proofs.cell_samples.DEFAULT_PROVEN_SAMPLES`; a negative number switches the sampling off.
"""

from __future__ import annotations

import json
import os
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
    """A controller's spec dict from a name of the one registry (:func:`rta.registry.parse`):
    every built-in (``orca-drive``, ``ppo``, ``ppo-fast``, ``ppo-shield``, ``avo``, ``dqn-idm``,
    ``dummy-slow``, ``dummy-aggressive``, ``toward-nearest``, ...), an MLP policy's ``.pt``,
    ``module:attr`` or ``spec:{json}``; not ``simplex/...`` (the proofs check one controller)."""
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
        sampled = None
        if ok and opts.get("proven_samples") is not None:
            from proofs.cell_samples import sample_cell

            sampled = sample_cell(po, cell, region, spec, guarded=opts["guarded"], horizon=opts["horizon"],
                                  n_random=opts["proven_samples"], seed=seed, po3_steps=opts["po3_sample_steps"])
    except Exception as exc:  # a cell whose check raised (the controller crashed): an error, with the message
        status, detail, trace, sampled = "error", f"check raised {type(exc).__name__}: {exc}", None, None
    rests_on = None
    if status == "proven" and po == "PO3":
        rests_on = "controller" if detail.startswith("rests on the controller") else "backup"
    extra: dict[str, Any] = {}
    if sampled is not None:
        extra["samples"] = {k: v for k, v in sampled.items() if k != "failure"}
        extra["sample_failure"] = sampled["failure"]
    return cell.record(po, region_d, status, detail, rests_on=rests_on,
                       trace=None if trace is None else json.loads(trace.to_json()),
                       seconds=round(time.perf_counter() - t0, 3), **extra)


def _proven_samples(n: int | None) -> int | None:
    """The random points per proven cell (``None``: no sampling)."""
    from proofs.cell_samples import DEFAULT_PROVEN_SAMPLES

    if n is None:
        env = os.environ.get("SIMPLEX_DRIVE_PROVEN_SAMPLES", "").strip()
        if not env:
            return DEFAULT_PROVEN_SAMPLES
        if env.lower() in ("off", "none", "no"):
            return None
        try:
            n = int(env)
        except ValueError:
            raise InvalidInputError(
                f"verify: expected SIMPLEX_DRIVE_PROVEN_SAMPLES a number of random points or 'off', got {env!r}"
            ) from None
    if isinstance(n, bool) or not isinstance(n, int):
        raise InvalidInputError(f"verify: expected proven_samples an int or None, got {n!r}")
    return None if n < 0 else n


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
    proven_samples: int | None = None,
    po3_sample_steps: int | None = None,
) -> dict[str, Any]:
    """Check the obligations and write the report (see the module docstring).

    ``proven_samples``: random points per proven cell besides its corners and centre, each
    run under every behaviour of :func:`proofs.cell_samples.behaviours` (``None``: the
    environment's ``SIMPLEX_DRIVE_PROVEN_SAMPLES`` or the small default; negative: no
    sampling); ``po3_sample_steps``: the policy steps of a PO3 sample. Raises
    :class:`proofs.cell_samples.ProvenCellFalsifiedError` (after writing the report) when a
    proven cell fails a sample."""
    from proofs.cell_samples import PO3_STEPS, ProvenCellFalsifiedError, failed_record

    n_proven = _proven_samples(proven_samples)
    po3_steps = PO3_STEPS if po3_sample_steps is None else int(po3_sample_steps)
    if po3_steps < 1:
        raise InvalidInputError(f"verify: expected po3_sample_steps >= 1, got {po3_sample_steps!r}")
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
                              "samples_per_cell": samples, "proven_samples_per_cell": n_proven,
                              "po3_sample_steps": po3_steps, "workers": workers, "backend": backend,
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
    opts = {"controller": spec, "guarded": guarded, "horizon": horizon_periods, "samples": samples, "premise": premise,
            "proven_samples": n_proven, "po3_sample_steps": po3_steps}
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
    failures: list[dict[str, Any]] = []
    for k, c in enumerate(cells):
        f = c.pop("sample_failure", None)
        if f is None:
            continue
        slug = _slug(Region.from_dict(c["region"]))
        name = f"{c['obligation']}_{slug}_{c['i']}_{c['j']}_sample.json"
        (out / "traces" / name).write_text(json.dumps(f["trace"]) + "\n")
        cells[k] = failed_record(c, f, f"traces/{name}")
        cells[k]["sample_failure"] = {x: f[x] for x in ("behaviour", "point", "violation")}
        cells[k]["sample_trace_file"] = f"traces/{name}"
        failures.append({"obligation": c["obligation"], "region": _region_name(Region.from_dict(c["region"])),
                         "i": c["i"], "j": c["j"], "gap_m": c["gap_m"], "rel_speed_mps": c["rel_speed_mps"],
                         "behaviour": f["behaviour"], "violation": f["violation"],
                         "trace_file": str(out / "traces" / name)})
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
            report["results"][po]["proven_samples"] = _sample_summary(mine, regs, n_proven)
    report["cells"] = cells
    report["proven_cell_failures"] = failures
    report["counterexample_traces"] = n_tr
    report["wall_s"] = round(time.perf_counter() - t0, 1)
    (out / "report.json").write_text(json.dumps(report, indent=1) + "\n")
    _maps(out, report, regs)
    _write_md(out, report)
    if failures:
        raise ProvenCellFalsifiedError(
            f"verify: {len(failures)} PROVEN cell(s) failed a highway-env sample — the proof, the model or the "
            "simulation is wrong: "
            + "; ".join(f"{f['obligation']} {f['region']} cell ({f['i']}, {f['j']}) gap {f['gap_m']} m, rel. speed "
                        f"{f['rel_speed_mps']} m/s, {f['behaviour']}: {f['violation']} — replay: simplex-drive replay "
                        f"{f['trace_file']}" for f in failures[:5])
            + (f"; ... {len(failures) - 5} more in {out / 'report.json'}" if len(failures) > 5 else ""),
            failures,
        )
    return report


def _sample_summary(mine: list[dict[str, Any]], regs: list[Region], n_random: int | None) -> dict[str, Any]:
    """How the proven cells of one obligation fared in highway-env (``None`` when not sampled)."""
    if n_random is None:
        return {"enabled": False}
    sampled = [c for c in mine if "samples" in c]
    runs = [c["samples"]["samples"] for c in sampled]
    passed = [c["samples"]["passed"] for c in sampled]
    beh: dict[str, dict[str, int]] = {}
    for c in sampled:
        for name, b in c["samples"]["by_behaviour"].items():
            t = beh.setdefault(name, {"run": 0, "passed": 0, "realised": 0, "skipped": 0, "other_caused_collisions": 0})
            for k in t:
                t[k] += int(b.get(k, 0))
    per_region = {}
    for reg in regs:
        rc = Counter(f"{c['samples']['passed']}/{c['samples']['samples']}" for c in sampled if _same(c["region"], reg))
        name = _region_name(reg)
        while name in per_region:
            name += "'"
        per_region[name] = dict(rc)
    return {"enabled": True, "random_points_per_cell": n_random, "cells_sampled": len(sampled),
            "samples": sum(runs), "passed": sum(passed),
            "failed_cells": sum(1 for c in mine if c.get("sample_failure")),
            "skipped": sum(c["samples"]["skipped"] for c in sampled),
            "per_cell_min": min(runs) if runs else 0, "per_cell_max": max(runs) if runs else 0,
            "passed_per_cell_by_region": per_region, "by_behaviour": beh}


def _slug(reg: Region) -> str:
    return _region_name(reg).replace(" (off-centre)", "-off-centre")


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
        + ("proven cells not sampled; " if rep.get("proven_samples_per_cell") is None else
           f"proven cells sampled in highway-env at corners, centre and {rep['proven_samples_per_cell']} random "
           f"point(s) (PO3 samples {rep.get('po3_sample_steps')} steps); ")
        + f"{rep['workers']} worker(s), backend {rep['backend']}; {rep['wall_s']} s.",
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
            ps = r.get("proven_samples") or {}
            if ps.get("enabled"):
                lines.append(
                    f"  * proven cells sampled in highway-env (corners, centre, {ps['random_points_per_cell']} random "
                    f"point(s), each under every behaviour): {ps['cells_sampled']} cells, {ps['samples']} samples, "
                    f"{ps['passed']} passed, {ps['failed_cells']} cells FAILED, {ps['skipped']} skipped (a queue or "
                    f"lane-change world not covered); per cell {ps['per_cell_min']}-{ps['per_cell_max']} samples; "
                    "passed/run per cell, by region: "
                    + "; ".join(f"{k}: " + ", ".join(f"{n} cells {pr}" for pr, n in v.items())
                                for k, v in ps["passed_per_cell_by_region"].items() if v)
                    + "; by behaviour (run / passed / realised / skipped / collisions the other caused): "
                    + ", ".join(f"{k} {b['run']}/{b['passed']}/{b['realised']}/{b['skipped']}/"
                                f"{b.get('other_caused_collisions', 0)}" for k, b in ps["by_behaviour"].items())
                )
            elif "proven_samples" in r:
                lines.append("  * proven cells not sampled in highway-env (sampling off)")
            if r.get("error"):
                lines.append(
                    f"  * **ERROR**: the check raised in {r['error']} cells (the controller, not the obligation); "
                    f"the first: {r['first_error']}"
                )
    lines += ["", "Maps: " + ", ".join(f"`{p.name}`" for p in sorted(out.glob("map_*.png"))), ""]
    bad = rep.get("proven_cell_failures") or []
    if bad:
        lines += ["## PROVEN cells that FAILED a highway-env sample (replay with `simplex-drive replay FILE`)", ""]
        for f in bad:
            lines.append(
                f"* **{f['obligation']} {f['region']} cell ({f['i']}, {f['j']})** gap {f['gap_m']} m, rel. speed "
                f"{f['rel_speed_mps']} m/s, {f['behaviour']}: {f['violation']} — replay: "
                f"`simplex-drive replay {f['trace_file']}`"
            )
        lines.append("")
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
