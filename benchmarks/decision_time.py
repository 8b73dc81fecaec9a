"""The runtime monitor's decision time, the Python reference against the compiled kernels
(``reach.solve.kernels``) back to back in one run on the same decisions, beside highway-env's own
step time; for switch and filter mode, k = 1 and k = 4, and as the vehicles on the road grow.

    python benchmarks/decision_time.py [--controller simplex/ppo-shield] [--density 1.5] [--seeds 0] \
        [--steps 40] [--vehicles 12,24,48,96,200] [--json docs/bench/decision_time.json]

Each configuration runs the same seeded episode twice, through a fresh controller each time:
with the reference (``kernels.set_enabled(False)``, what ``SIMPLEX_DRIVE_COMPILED=0`` selects)
and with the compiled path; the commands of the two runs are compared (the same decisions, or
the benchmark says so and fails). The kernels are compiled (or loaded from numba's cache) before
any run, and the first decision of every run is left out of the figures (the PPO's first forward,
the caches). Reported per configuration and path: the median and p99 decision time (ms), the
median env step (ms), their ratio, and the compiled path's speed-up. Not a timed test.
"""

from __future__ import annotations

import argparse
import json
import platform
import time
from typing import Any

import numpy as np

from reach.solve import kernels


def _run(controller: str, horizon: int, intervention: str, density: float, seed: int, steps: int,
         vehicles: int | None) -> dict[str, Any]:
    from rta import closed_loop
    from rta.controllers import ActuatorLimits
    from rta.controllers.base import Resettable
    from rta.evaluation import make_controller
    from rta.highway import make_env

    ctrl = make_controller(controller, horizon, intervention)
    if isinstance(ctrl, Resettable):
        ctrl.reset()
    env = make_env(density, seed=seed, **({} if vehicles is None else {"vehicles_count": vehicles}))
    dec, env_ms, cmds, others = [], [], [], []
    for st in closed_loop.run(env, closed_loop.policy(ctrl), steps, limits=ActuatorLimits()):
        dec.append(st.decision_ms)
        env_ms.append(st.env_ms)
        cmds.append((float(st.command[0]), float(st.command[1])))
        others.append(len(st.world.others))
    return {"decision_ms": dec[1:], "env_ms": env_ms[1:], "commands": cmds, "vehicles": int(max(others, default=0))}


def _figures(r: dict[str, Any]) -> dict[str, float]:
    d, e = np.asarray(r["decision_ms"]), np.asarray(r["env_ms"])
    if d.size == 0:
        return {"decisions": 0}
    return {"decisions": int(d.size), "median_ms": round(float(np.median(d)), 3),
            "p99_ms": round(float(np.percentile(d, 99)), 3), "env_step_ms_median": round(float(np.median(e)), 3),
            "ratio_to_env_step": round(float(np.median(d) / np.median(e)), 4)}


def _pair(label: str, **kw: Any) -> dict[str, Any]:
    kernels.set_enabled(False)
    ref = _run(**kw)
    kernels.set_enabled(True)
    comp = _run(**kw)
    fr, fc = _figures(ref), _figures(comp)
    same = ref["commands"] == comp["commands"]
    row = {"config": label, **{k: v for k, v in kw.items() if k != "controller"}, "vehicles_on_road": ref["vehicles"],
           "same_decisions": same, "reference": fr, "compiled": fc,
           "speedup_median": round(fr["median_ms"] / fc["median_ms"], 2) if fc.get("median_ms") else None}
    print(f"{label:<34} vehicles {ref['vehicles']:>3}  reference {fr.get('median_ms', 0):7.2f} ms (p99 "
          f"{fr.get('p99_ms', 0):7.2f})  compiled {fc.get('median_ms', 0):7.2f} ms (p99 {fc.get('p99_ms', 0):7.2f})  "
          f"x{row['speedup_median']}  env {fc.get('env_step_ms_median', 0):6.2f} ms  ratio "
          f"{fr.get('ratio_to_env_step', 0):.3f} -> {fc.get('ratio_to_env_step', 0):.3f}  same={same}", flush=True)
    return row


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--controller", default="simplex/ppo-shield")
    ap.add_argument("--density", type=float, default=1.5)
    ap.add_argument("--seeds", default="0")
    ap.add_argument("--steps", type=int, default=40)
    ap.add_argument("--vehicles", default="12,24,48,96,200", help="vehicles_count values ('' to skip)")
    ap.add_argument("--json", default=None)
    args = ap.parse_args(argv)
    t0 = time.perf_counter()
    if not kernels.set_enabled(True):
        print("the compiled kernels are not available: only the reference would run")
        return 2
    compile_s = time.perf_counter() - t0
    print(f"kernels compiled or loaded from numba's cache in {compile_s:.2f} s (this process's first warm-up: "
          f"{kernels.COMPILE_S:.2f} s)")
    rows = []
    seeds = [int(s) for s in args.seeds.split(",") if s]
    base = {"controller": args.controller, "density": args.density, "steps": args.steps}
    for seed in seeds:
        for horizon in (1, 4):
            for mode in ("switch", "filter"):
                rows.append(_pair(f"k={horizon} {mode} seed {seed}", horizon=horizon, intervention=mode, seed=seed,
                                  vehicles=None, **base))
        for n in [int(v) for v in args.vehicles.split(",") if v]:
            rows.append(_pair(f"k=1 switch seed {seed} vehicles_count={n}", horizon=1, intervention="switch",
                              seed=seed, vehicles=n, **base))
    out = {"benchmark": "decision_time", "controller": args.controller, "density": args.density,
           "steps": args.steps, "seeds": seeds, "numba": getattr(kernels.numba, "__version__", None),
           "compile_or_cache_load_s": round(compile_s, 3), "machine": platform.processor() or platform.machine(),
           "python": platform.python_version(), "rows": rows,
           "all_same_decisions": all(r["same_decisions"] for r in rows)}
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(out, fh, indent=1)
    return 0 if out["all_same_decisions"] else 1


if __name__ == "__main__":
    raise SystemExit(main())
