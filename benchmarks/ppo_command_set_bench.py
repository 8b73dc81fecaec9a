"""Tightness and time of the attention PPO's set-valued bound (``command_set``).

    python benchmarks/ppo_command_set_bench.py [--weights PATH] [--samples 1000] [--json PATH]

For world sets of ±0.1 m, ±0.5 m and ±1 m position uncertainty around states of seeded Table
II episodes: width of the bound / width of the sampled commands (per command axis; a zero
sample width reports the bound's width instead), escapes (must be 0), and the time per call,
for each propagation method (ibp, deepz, deept).
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

from rta.highway import make_env
from rta.highway.adapter import world_from_env
from rta.learning.bounds import command_bounds
from rta.learning.controller import DEFAULT_WEIGHTS, AttentionPPO
from rta.world import WorldSet


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--weights", default=str(DEFAULT_WEIGHTS))
    ap.add_argument("--samples", type=int, default=1000)
    ap.add_argument("--states", type=int, default=3)
    ap.add_argument("--json", default=None)
    args = ap.parse_args(argv)
    ppo = AttentionPPO.load(args.weights)
    rng = np.random.default_rng(0)
    worlds = []
    for seed in range(args.states):
        env = make_env(1.5, seed=seed)
        for _ in range(6):
            env.step(np.zeros(2))
        worlds.append(world_from_env(env))
    rows = []
    for pos in (0.1, 0.5, 1.0):
        for method in ("ibp", "deepz", "deept"):
            widths, samples, times, escapes = [], [], [], 0
            for w in worlds:
                ws = WorldSet.around(w, position_m=pos)
                t0 = time.perf_counter()
                box = command_bounds(ppo, ws, method)
                times.append(time.perf_counter() - t0)
                cmds = np.array([ppo.command(ws.sample(rng)) for _ in range(args.samples)])
                escapes += int(sum(not box.contains_point(c, tol=1e-9) for c in cmds))
                widths.append(box.upper - box.lower)
                samples.append(cmds.max(axis=0) - cmds.min(axis=0))
            W, S = np.array(widths), np.array(samples)
            ratio = np.where(S > 1e-12, W / np.maximum(S, 1e-12), np.nan)
            rows.append(
                {
                    "position_m": pos,
                    "method": method,
                    "escapes": escapes,
                    "bound_width_mean": W.mean(axis=0).tolist(),
                    "sample_width_mean": S.mean(axis=0).tolist(),
                    "ratio_median": [
                        float(np.nanmedian(ratio[:, i])) if np.any(np.isfinite(ratio[:, i])) else None for i in range(2)
                    ],
                    "time_ms_median": 1e3 * float(np.median(times)),
                }
            )
            print(json.dumps(rows[-1]), flush=True)
    if args.json:
        with open(args.json, "w") as fh:
            json.dump({"benchmark": "ppo_command_set", "weights": args.weights, "rows": rows}, fh, indent=1)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
