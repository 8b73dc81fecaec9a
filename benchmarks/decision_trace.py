"""Decision traces for a fixed set of seeds: every step's mode, source and command, so that a
refactoring can show the closed loop unchanged (``--compare`` against a saved trace).

    python benchmarks/decision_trace.py --json out/trace_before.json
    python benchmarks/decision_trace.py --json out/trace_after.json --compare out/trace_before.json
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path


def trace(name: str, density: float, seed: int, steps: int, horizon: int, progress: bool = True) -> dict:
    from rta.evaluation import make_controller, run_episode

    ctrl = make_controller(name, horizon)
    if not progress and hasattr(getattr(ctrl, "monitor", None), "progress_periods"):
        ctrl.monitor.progress_periods = None  # the paper's switching alone (a trace from before the rule)
    rows: list[list] = []
    rec = run_episode(
        ctrl, density, seed, max_steps=steps, step_hook=lambda k, w, cmd: rows.append([k, float(cmd[0]), float(cmd[1])])
    )
    mon = getattr(ctrl, "monitor", None)
    if mon is not None:
        for r, d in zip(rows, mon.history, strict=True):
            r += [d.mode.value, d.source, d.reason, d.guarantee, bool(d.progress_rule),
                  sorted(f"{v.premise}:{v.vehicle}" for v in d.assumption_violations)]
    return {"controller": name, "density": density, "seed": seed, "steps": rows, "collided": rec.collided,
            "error": rec.error}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--controllers", default="orca-drive,simplex/ppo")
    ap.add_argument("--densities", default="1,1.5,2")
    ap.add_argument("--seeds", type=int, default=10)
    ap.add_argument("--steps", type=int, default=200)
    ap.add_argument("--horizon", type=int, default=1)
    ap.add_argument("--no-progress", action="store_true", help="the monitor's progress rule off")
    ap.add_argument("--json", required=True)
    ap.add_argument(
        "--compare", default=None, help="a trace to compare with: commands to 1e-9, modes and sources equal"
    )
    a = ap.parse_args()
    out = [trace(c, float(d), s, a.steps, a.horizon, not a.no_progress) for c in a.controllers.split(",")
           for d in a.densities.split(",") for s in range(a.seeds)]
    Path(a.json).write_text(json.dumps(out) + "\n")
    if a.compare is None:
        return 0
    ref = {(t["controller"], t["density"], t["seed"]): t for t in json.loads(Path(a.compare).read_text())}
    bad = 0
    for t in out:
        r = ref.get((t["controller"], t["density"], t["seed"]))
        if r is None:
            continue
        for x, y in zip(t["steps"], r["steps"], strict=False):
            same = x[0] == y[0] and abs(x[1] - y[1]) <= 1e-9 and abs(x[2] - y[2]) <= 1e-9 and x[3:] == y[3:]
            if not same:
                print(f"DIFFER {t['controller']} d={t['density']} seed={t['seed']} step {x[0]}: {x[1:]} vs {y[1:]}")
                bad += 1
                break
        if len(t["steps"]) != len(r["steps"]):
            print(
                f"DIFFER {t['controller']} d={t['density']} seed={t['seed']}: {len(t['steps'])} vs {len(r['steps'])} "
                "steps"
            )
            bad += 1
    print(f"{len(out)} traces compared, {bad} differ")
    return 1 if bad else 0


if __name__ == "__main__":
    raise SystemExit(main())
