"""Re-judge the ego-caused column of baseline rows: old rule (kept here as _ego_caused_v1) and
the new package rule (as run_episode calls it: before/after only; and with the episode's
history), on the same episodes. density 1.5, seeds 0-9, one worker."""
import json
import math
import sys
import time

import rta.eval.episode as ev  # run_episode calls its ego_caused (rta.eval.responsibility)
from rta.evaluation import make_controller, run_episode


def _ego_caused_v1(before, after, threshold_rad=0.03):
    ego = before.ego
    crashed = [i for i, o in enumerate(after.others) if o.crashed]
    if not crashed:
        return True, None
    i = min(crashed, key=lambda j: math.hypot(before.others[j].x_m - ego.x_m, before.others[j].y_m - ego.y_m))
    o = before.others[i]
    behind = o.x_m + o.length_m / 2 <= ego.x_m - ego.length_m / 2
    cutting_in = abs(o.heading_rad) > threshold_rad and math.copysign(1.0, o.heading_rad) == math.copysign(
        1.0, ego.y_m - o.y_m)
    if ego.speed_mps < 0.0 or after.ego.speed_mps < 0.0:
        return True, i
    if o.speed_mps < 0.0 or after.others[i].speed_mps < 0.0:
        return False, i
    return (not behind and not cutting_in), i


NEW = ev.ego_caused
ROWS = [(r, 4) for r in sys.argv[5].split(",")]
DENS = [float(x) for x in sys.argv[2].split(",")]
SEEDS = range(int(sys.argv[3]), int(sys.argv[4]))
out = open(sys.argv[1], "a")
for name, k in ROWS:
    for seed, dens in [(s_, d_) for d_ in DENS for s_ in SEEDS]:
        worlds, judged = [], {}

        def hook(_k, world, _cmd):
            worlds.append(world)

        def wrapped(before, after, **kw):
            hist = worlds[:-1]
            judged["v1"] = _ego_caused_v1(before, after)
            judged["new_with_history"] = NEW(before, after, history=hist)
            r = NEW(before, after, **kw)
            judged["new"] = r
            e, o = before.ego, (before.others[r[1]] if r[1] is not None else None)
            judged["ctx"] = {"ego": [round(e.x_m, 2), round(e.y_m, 2), round(e.heading_rad, 3), round(e.speed_mps, 3)],
                             "other": None if o is None else [round(o.x_m, 2), round(o.y_m, 2), round(o.heading_rad, 3),
                                                               round(o.speed_mps, 3), o.crashed],
                             "ego_after_speed": after.ego.speed_mps}
            return r

        ev.ego_caused = wrapped
        t0 = time.time()
        try:
            rec = run_episode(make_controller(name, k), dens, seed, step_hook=hook)
        finally:
            ev.ego_caused = NEW
        d = {"row": name, "density": dens, "seed": seed, "collided": rec.collided, "ego_caused_recorded": rec.ego_caused,
             "collision_step": rec.collision_step, "error": rec.error, "seconds": round(time.time() - t0, 1),
             **{kk: (list(v) if isinstance(v, tuple) else v) for kk, v in judged.items()}}
        out.write(json.dumps(d) + "\n")
        out.flush()
        print(name, seed, rec.collided, judged.get("v1"), judged.get("new"), judged.get("new_with_history"), d["seconds"], flush=True)
