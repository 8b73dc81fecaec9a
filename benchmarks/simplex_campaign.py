"""Simplex-Drive (the runtime monitor with ORCA-Drive as BC) with a given AC, seeded episodes
per density.

    python benchmarks/simplex_campaign.py --advanced dummy-slow [--episodes 50] [--densities 1,1.5,2] [--workers 2] \
        [--json PATH]

Prints JSON per density: Table I's metrics plus the BC active ratio, switches per episode and
the monitor's decision time (median, p99), and the environment's own step time measured in
the same episodes (their ratio is the monitor's overhead).
"""

from __future__ import annotations

import argparse
import json
import time

from rta.evaluation import evaluate

PAPER_BC_ACTIVE = {"dummy-slow": "23% -> 35% (density up)", "dummy-aggressive": "51% -> 58% (density up)"}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--advanced", default="dummy-slow")
    ap.add_argument("--episodes", type=int, default=50)
    ap.add_argument("--densities", default="1,1.5,2")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--horizon", type=int, default=1, help="k of Eq. (1) (docs/evaluation.md)")
    ap.add_argument("--json", default=None)
    args = ap.parse_args(argv)
    out = {"benchmark": "simplex_campaign", "advanced": args.advanced, "episodes": args.episodes, "densities": [],
           "paper_bc_active": PAPER_BC_ACTIVE.get(args.advanced)}
    for d in (float(x) for x in args.densities.split(",")):
        t0 = time.perf_counter()
        res = evaluate(f"simplex/{args.advanced}", d, args.episodes, args.seed, workers=args.workers,
                       horizon_periods=args.horizon)
        res["wall_s"] = time.perf_counter() - t0
        m = res["metrics"]
        if m.get("decision_ms_median") and m.get("env_step_ms_median"):
            m["decision_to_env_step_ratio"] = m["decision_ms_median"] / m["env_step_ms_median"]
        out["densities"].append(res)
        print(json.dumps({"density": d, "metrics": m}), flush=True)
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(out, fh, indent=1)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
