"""The runtime monitor's decision time with every vehicle on the road considered (k = 4),
against the environment's own step time measured in the same episodes.

    python benchmarks/decision_time.py [--advanced dummy-slow] [--episodes 2] [--steps 100] [--intervention switch] \
        [--json PATH]
"""

from __future__ import annotations

import argparse
import json

import numpy as np

from rta import closed_loop
from rta.controllers import ActuatorLimits, OrcaDrive
from rta.evaluation import CONTROLLERS
from rta.highway import make_env
from rta.monitor import RuntimeMonitor


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--advanced", default="dummy-slow")
    ap.add_argument("--episodes", type=int, default=2)
    ap.add_argument("--steps", type=int, default=100)
    ap.add_argument("--density", type=float, default=1.5)
    ap.add_argument("--horizon", type=int, default=4)
    ap.add_argument("--intervention", default="switch", help="switch or filter")
    ap.add_argument("--json", default=None)
    args = ap.parse_args(argv)
    lim = ActuatorLimits()
    dec, env_ms, others = [], [], []
    for ep in range(args.episodes):
        env = make_env(args.density, seed=ep)
        mon = RuntimeMonitor(CONTROLLERS[args.advanced](), OrcaDrive(), horizon_periods=args.horizon,
                             intervention=args.intervention)
        for st in closed_loop.run(env, closed_loop.policy(mon), args.steps, limits=lim):
            others.append(len(st.world.others))
            dec.append(st.decision_ms)
            env_ms.append(st.env_ms)
    out = {
        "benchmark": "decision_time", "advanced": args.advanced, "horizon_periods": args.horizon,
        "intervention": args.intervention, "decisions": len(dec),
        "vehicles_considered": int(np.max(others)), "decision_ms_median": float(np.median(dec)),
        "decision_ms_p99": float(np.percentile(dec, 99)), "env_step_ms_median": float(np.median(env_ms)),
        "ratio_decision_to_env_step": float(np.median(dec) / np.median(env_ms)),
    }
    print(json.dumps(out, indent=2))
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(out, fh, indent=1)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
