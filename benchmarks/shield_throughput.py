"""Training throughput through the shield: environment steps per second of an agent stepping
``rta.SimplexShield`` (ORCA-Drive as BC, the agent's actions proposed to the monitor) beside the
bare environment, on the same seeded episodes, back to back in one run; with the compiled
kernels and with the Python reference (``reach.solve.kernels.set_enabled``).

    python benchmarks/shield_throughput.py [--density 1.5] [--seeds 0,1] [--steps 60] \
        [--json docs/bench/shield_throughput.json]

The agent is a fixed random policy (a seeded Gaussian over the continuous action space, the
exploration noise of an untrained PPO): what a training run sends through the shield. Each
configuration runs the same episodes; the first step of each episode (the reset, the first
decision) is left out. Target (issue 30): the shielded steps per second >= 0.8 of the bare
environment's. Not a timed test.
"""

from __future__ import annotations

import argparse
import json
import platform
import time
from pathlib import Path
from typing import Any

import numpy as np


def _episode(density: float, seed: int, steps: int, shielded: bool) -> list[float]:
    from rta import OrcaDrive
    from rta.highway import make_env
    from rta.highway.shield import SimplexShield

    env = make_env(density, seed=seed)
    if shielded:
        env = SimplexShield(env, baseline=OrcaDrive(), horizon_periods=1, progress_periods=2)
    rng = np.random.default_rng(seed)
    env.reset(seed=seed)
    times = []
    for _ in range(steps):
        a = np.clip(rng.normal(0.3, 0.5, size=env.action_space.shape), -1.0, 1.0).astype(np.float32)
        t0 = time.perf_counter()
        _, _, term, trunc, _ = env.step(a)
        times.append(time.perf_counter() - t0)
        if term or trunc:
            break
    env.close()
    return times[1:]


def _config(density: float, seeds: list[int], steps: int, shielded: bool) -> dict[str, Any]:
    t = [x for s in seeds for x in _episode(density, s, steps, shielded)]
    return {"steps": len(t), "steps_per_s": round(len(t) / sum(t), 2), "step_ms_median": round(1e3 * float(np.median(t)), 3)}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--density", type=float, default=1.5)
    ap.add_argument("--seeds", default="0,1")
    ap.add_argument("--steps", type=int, default=60)
    ap.add_argument("--json", default=None)
    a = ap.parse_args(argv)
    from reach.solve import kernels

    seeds = [int(s) for s in a.seeds.split(",")]
    kernels.warm_up()
    _episode(a.density, seeds[0], 3, True)  # imports, the policy's and the kernels' first calls
    out: dict[str, Any] = {"density": a.density, "seeds": seeds, "steps_per_episode": a.steps,
                           "machine": f"{platform.machine()} {platform.processor() or ''}".strip(), "rows": {}}
    for label, shielded, compiled in (("bare", False, True), ("shield, compiled", True, True),
                                      ("shield, reference", True, False)):
        kernels.set_enabled(compiled)
        out["rows"][label] = _config(a.density, seeds, a.steps, shielded)
    kernels.set_enabled(True)
    bare = out["rows"]["bare"]["steps_per_s"]
    for label, row in out["rows"].items():
        row["ratio_to_bare"] = round(row["steps_per_s"] / bare, 3)
        print(f"{label:20s} {row['steps_per_s']:7.2f} steps/s  median step {row['step_ms_median']:7.2f} ms  "
              f"ratio to bare {row['ratio_to_bare']:.3f}")
    if a.json:
        Path(a.json).write_text(json.dumps(out, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
