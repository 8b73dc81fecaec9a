"""The compiled Euler sub-step (``reach.solve.kernels``) against its Python reference
(``reach.solve.substep._euler_substep_reference``) on the sub-steps of real decisions: every
one compared bit for bit, and both timed.

    python benchmarks/compiled_substep.py [--controller simplex/ppo-shield] [--horizon 1] \
        [--density 1.5] [--seeds 0,1] [--steps 60] [--repeat 20] [--json PATH]

The sub-steps are recorded (with the reference running) from the episodes of ``--controller``
(``rta.evaluation.make_controller`` and ``run_episode``, Table I's scenario); each is replayed
through both, ``--repeat`` times for the timing. Reported: how many were compared, how many by
branch of the speed clip, how many differ and the largest difference (0 when equal to the last
bit), the median time per sub-step of each and their ratio, and the compile time (first call).
"""

from __future__ import annotations

import argparse
import json
import sys
import time

import numpy as np

import reach.solve.bicycle_reach as br
from reach.solve import kernels, substep


def _record(controller: str, horizon: int, density: float, seeds: list[int], steps: int) -> list[tuple]:
    from rta.evaluation import make_controller, run_episode

    calls: list[tuple] = []
    orig = br._euler_substep

    def spy(c, G, dt, params):
        calls.append((c.copy(), G.copy(order="K"), float(dt), params))  # the layout kept: it decides the sums
        return orig(c, G, dt, params)

    was = kernels.enabled()
    kernels.set_enabled(False)
    br._euler_substep = spy
    try:
        for seed in seeds:
            run_episode(make_controller(controller, horizon), density, seed, max_steps=steps)
    finally:
        br._euler_substep = orig
        kernels.set_enabled(was)
    return calls


def _branch(c: np.ndarray, G: np.ndarray, params) -> str:
    r = float(np.abs(G[3]).sum())
    lo, hi = c[3] - r, c[3] + r
    vmin, vmax = params.min_speed_mps, params.max_speed_mps
    if lo >= vmin and hi <= vmax:
        return "inside"
    if lo > vmax or hi < vmin:
        return "beyond"
    if lo < vmin and hi > vmax:
        return "both"
    return "straddle"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--controller", default="simplex/ppo-shield")
    ap.add_argument("--horizon", type=int, default=1)
    ap.add_argument("--density", type=float, default=1.5)
    ap.add_argument("--seeds", default="0,1")
    ap.add_argument("--steps", type=int, default=60)
    ap.add_argument("--repeat", type=int, default=20)
    ap.add_argument("--json", default=None)
    args = ap.parse_args(argv)
    t0 = time.perf_counter()
    if not kernels.set_enabled(True):
        print("the compiled kernels are not available (numba missing, or they disagree with the reference)",
              file=sys.stderr)
        return 2
    compile_s = time.perf_counter() - t0
    calls = _record(args.controller, args.horizon, args.density, [int(s) for s in args.seeds.split(",")], args.steps)
    k = kernels.euler_substep
    branches: dict[str, int] = {}
    layouts = {"C": sum(G.flags.c_contiguous for _, G, _, _ in calls)}
    layouts["F"] = len(calls) - layouts["C"]
    differ, worst = 0, 0.0
    t_py, t_nb = [], []
    for c, G, dt, prm in calls:
        branches[_branch(c, G, prm)] = branches.get(_branch(c, G, prm), 0) + 1
        cn, Gn, ch = substep._euler_substep_reference(c, G, dt, prm)
        ok, kc, kfull, kG = k(c, G, dt, prm.lr_m, prm.min_speed_mps, prm.max_speed_mps, substep._REL_MARGIN,
                              substep._ABS_MARGIN, 1.0, not G.flags.c_contiguous)
        same = (ok and kG.shape == Gn.shape and kfull.shape == ch[3].shape and kc.tobytes() == cn.tobytes()
                and kG.tobytes() == Gn.tobytes() and kfull.tobytes() == ch[3].tobytes())
        if not same:
            differ += 1
            if ok and kG.shape == Gn.shape and kfull.shape == ch[3].shape:
                worst = max(worst, float(np.max(np.abs(kc - cn))), float(np.max(np.abs(kG - Gn), initial=0.0)),
                            float(np.max(np.abs(kfull - ch[3]), initial=0.0)))
            else:
                worst = float("inf")
    for c, G, dt, prm in calls[:: max(1, len(calls) // 2000)]:
        s = time.perf_counter()
        for _ in range(args.repeat):
            substep._euler_substep_reference(c, G, dt, prm)
        t_py.append((time.perf_counter() - s) / args.repeat)
        s = time.perf_counter()
        for _ in range(args.repeat):
            substep._euler_substep(c, G, dt, prm)
        t_nb.append((time.perf_counter() - s) / args.repeat)
    py_us, nb_us = 1e6 * float(np.median(t_py)), 1e6 * float(np.median(t_nb))
    out = {
        "benchmark": "compiled_substep", "controller": args.controller, "horizon_periods": args.horizon,
        "density": args.density, "seeds": args.seeds, "steps": args.steps,
        "numba": getattr(kernels.numba, "__version__", None),
        "substeps_compared": len(calls), "by_branch": branches, "by_layout": layouts, "substeps_differing": differ,
        "largest_difference": worst,
        "python_us_median": round(py_us, 2), "compiled_us_median": round(nb_us, 2),
        "speedup": round(py_us / nb_us, 1), "compile_or_cache_load_s": round(compile_s, 2),
    }
    print(json.dumps(out, indent=2))
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(out, fh, indent=1)
    return 0 if differ == 0 else 1


if __name__ == "__main__":
    raise SystemExit(main())
