"""Fault injection: the monitor with a faulty AC (the PPO that raises, returns NaN, returns
out-of-range values or answers late on every ``every``-th decision), seeded episodes at one
density. Every fault must be a verdict (BC for that period, the reason said), never an escaped
exception, and the ego must not collide.

    python benchmarks/fault_injection.py [--episodes 20] [--density 2] [--workers 1] \
        [--json docs/bench/fault_injection.json]
"""

from __future__ import annotations

import argparse
import json
import math
import re
import time
from pathlib import Path
from typing import Any

KINDS = ("raise", "nan", "out-of-range", "late")


class FaultyAC:
    def __init__(self, kind: str, every: int = 3) -> None:
        from rta.learning.controller import AttentionPPO

        self.base = AttentionPPO.load_default()
        self.kind, self.every, self.n = kind, every, 0
        self.name = f"ppo-{kind}"

    def command(self, world: Any) -> tuple[float, float]:
        self.n += 1
        if self.n % self.every == 0:
            if self.kind == "raise":
                raise RuntimeError("injected fault")
            if self.kind == "nan":
                return (math.nan, 0.0)
            if self.kind == "out-of-range":
                return (50.0, 3.0)
            if self.kind == "late":
                time.sleep(0.15)
        return self.base.command(world)

    def command_set(self, world_set: Any) -> Any:
        return self.base.command_set(world_set)


def _episode(args: tuple[str, float, int]) -> dict[str, Any]:
    from rta.evaluation import SimplexController, run_episode

    kind, density, seed = args
    sc = SimplexController(FaultyAC(kind), horizon_periods=1)
    rec = run_episode(sc, density, seed)
    faults = sum(1 for d in sc.monitor.history if d.ac_fault)
    return {"kind": kind, "seed": seed, "collided": rec.collided, "ego_caused": rec.ego_caused, "error": rec.error,
            "steps": rec.steps, "faults_detected": faults, "bc_active_ratio": rec.bc_active_ratio,
            "fault_reasons": sorted({re.sub(r"[0-9.]+ ms >", "# ms >", (d.ac_fault or "").split(":")[0])[:60]
                                     for d in sc.monitor.history if d.ac_fault})}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--episodes", type=int, default=20)
    ap.add_argument("--density", type=float, default=2.0)
    ap.add_argument("--workers", type=int, default=1)
    ap.add_argument("--json", default=None)
    args = ap.parse_args(argv)
    from tqdm import tqdm

    from rta.parallel import run_jobs

    jobs = [(k, args.density, s) for k in KINDS for s in range(args.episodes)]
    t0 = time.perf_counter()
    rows = [r for _, r in tqdm(run_jobs(_episode, jobs, workers=args.workers), total=len(jobs), unit="ep")]
    summary = {}
    for k in KINDS:
        mine = [r for r in rows if r["kind"] == k]
        summary[k] = {"episodes": len(mine), "collisions": sum(r["collided"] for r in mine),
                      "ego_caused": sum(r["collided"] and r["ego_caused"] for r in mine),
                      "escaped_exceptions": sum(r["error"] is not None for r in mine),
                      "faults_detected": sum(r["faults_detected"] for r in mine),
                      "reasons": sorted({x for r in mine for x in r["fault_reasons"]})}
    rep = {
        "density": args.density,
        "episodes_per_kind": args.episodes,
        "summary": summary,
        "wall_s": round(time.perf_counter() - t0, 1),
        "per_episode": rows,
    }
    print(json.dumps({k: v for k, v in rep.items() if k != "per_episode"}, indent=1))
    if args.json:
        Path(args.json).write_text(json.dumps(rep, indent=1) + "\n")
    ok = all(
        v["collisions"] == 0 and v["escaped_exceptions"] == 0 and v["faults_detected"] > 0 for v in summary.values()
    )
    return 0 if ok else 1


if __name__ == "__main__":
    raise SystemExit(main())
