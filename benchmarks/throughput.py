"""Campaign throughput: Simplex-Drive against highway-env's own IDM/MOBIL ego (no monitor) on
the same seeds in the same run, and the speed-up of the Simplex campaign from 1 to 2 workers.

    python benchmarks/throughput.py [--episodes 4] [--density 1.5] [--json docs/bench/throughput.json]

Targets (issue): monitor overhead <= 25 % of the bare episode time; >= 1.7x from 1 to 2 workers.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path


def _campaign(name: str, episodes: int, density: float, workers: int, horizon: int) -> tuple[float, dict]:
    from rta.evaluation import evaluate

    t0 = time.perf_counter()
    out = evaluate(name, density, episodes, 100, workers=workers, progress=False, horizon_periods=horizon)
    return time.perf_counter() - t0, out["metrics"]


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--episodes", type=int, default=4)
    ap.add_argument("--density", type=float, default=1.5)
    ap.add_argument("--horizon", type=int, default=1)
    ap.add_argument("--json", default=None)
    args = ap.parse_args(argv)
    # one-time costs (imports of highway-env and torch, the first policy load) are paid by a
    # 3-step warm-up episode of each controller, timed apart: the overhead is per episode
    warm_s = {}
    for name in ("idm-mobil", "simplex/ppo"):
        t0 = time.perf_counter()
        from rta.evaluation import evaluate

        evaluate(name, args.density, 1, 999, workers=1, max_steps=3, progress=False, horizon_periods=args.horizon)
        warm_s[name] = round(time.perf_counter() - t0, 2)
    bare_s, bare_m = _campaign("idm-mobil", args.episodes, args.density, 1, args.horizon)
    simp_s, simp_m = _campaign("simplex/ppo", args.episodes, args.density, 1, args.horizon)
    simp2_s, _ = _campaign("simplex/ppo", args.episodes, args.density, 2, args.horizon)
    rep = {
        "episodes": args.episodes,
        "density": args.density,
        "horizon_periods": args.horizon,
        "seeds": f"100..{100 + args.episodes - 1}",
        "idm_mobil_bare": {
            "wall_s": round(bare_s, 2),
            "episodes_per_s": round(args.episodes / bare_s, 4),
            "env_step_ms_median": bare_m.get("env_step_ms_median"),
        },
        "simplex_ppo_1_worker": {
            "wall_s": round(simp_s, 2),
            "episodes_per_s": round(args.episodes / simp_s, 4),
            "decision_ms_median": simp_m.get("decision_ms_median"),
            "env_step_ms_median": simp_m.get("env_step_ms_median"),
        },
        "simplex_ppo_2_workers": {"wall_s": round(simp2_s, 2), "episodes_per_s": round(args.episodes / simp2_s, 4)},
        "monitor_overhead_vs_bare": round(simp_s / bare_s - 1.0, 3),
        "speedup_1_to_2_workers": round(simp_s / simp2_s, 3),
        "warm_up_s": warm_s,
        "collisions": {"idm_mobil": bare_m.get("collision_rate"), "simplex_ppo": simp_m.get("collision_rate")},
        "note": "an episode runs 200 steps unless the ego collides; the 1-worker runs follow a warm-up episode "
        "of each controller (imports, first policy load: warm_up_s); the 2-worker run's fresh processes pay "
        "their own imports, which disfavours the 2-worker figure slightly",
    }
    print(json.dumps(rep, indent=1))
    if args.json:
        Path(args.json).write_text(json.dumps(rep, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
