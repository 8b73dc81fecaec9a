"""ORCA-Drive alone on the Table II scenario: seeded episodes per density (Table I's row).

    python benchmarks/orca_drive_campaign.py [--episodes 50] [--densities 1,1.5,2] [--workers 2] [--json PATH]

Prints JSON: per density the metrics (target lane rate, collision rate, speed, distances,
decision time median / p99) against the paper's Table I figures, and every episode's record.
"""

from __future__ import annotations

import argparse
import json
import time

from rta.evaluation import evaluate

PAPER = {  # Table I, ORCA-Drive row: target lane rate, collision rate, avg speed, min dis, avg min dis
    1.0: {
        "target_lane_rate": 0.90,
        "collision_rate": 0.0,
        "avg_speed_mps": 17.44,
        "min_distance_m": 19.22,
        "avg_min_distance_m": 24.80,
    },
    1.5: {
        "target_lane_rate": 0.77,
        "collision_rate": 0.0,
        "avg_speed_mps": 14.96,
        "min_distance_m": 10.62,
        "avg_min_distance_m": 20.52,
    },
    2.0: {
        "target_lane_rate": 0.56,
        "collision_rate": 0.0,
        "avg_speed_mps": 15.27,
        "min_distance_m": 8.30,
        "avg_min_distance_m": 14.09,
    },
}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--episodes", type=int, default=50)
    ap.add_argument("--densities", default="1,1.5,2")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--json", default=None)
    args = ap.parse_args(argv)
    out = {"benchmark": "orca_drive_campaign", "episodes": args.episodes, "densities": []}
    for d in (float(x) for x in args.densities.split(",")):
        t0 = time.perf_counter()
        res = evaluate("orca-drive", d, args.episodes, args.seed, workers=args.workers)
        res["wall_s"] = time.perf_counter() - t0
        res["paper"] = PAPER.get(d)
        out["densities"].append(res)
        m = res["metrics"]
        print(json.dumps({"density": d, "metrics": m, "paper": PAPER.get(d)}), flush=True)
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(out, fh, indent=1)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
