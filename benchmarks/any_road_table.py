"""The monitor on other roads: per environment the network shield (rta.highway.network_shield)
with a full-throttle and a uniformly random agent, the same agents unshielded, and highway-env's
own IDM/MOBIL ego as a reference: episodes with an ego collision (and those with the ego moving
at the collision: the ego's under any rule; the responsibility rule of rta.eval.responsibility
reads straight lanes and does not apply here), steps with the ego's centre off
``road.drivable_outer``, mean speed, distance travelled by the ego's centre, the AC's share of the
decisions, the decision time (median / p99) beside the environment's step.

    python benchmarks/any_road_table.py --episodes 20 --steps 40 --out out/any_road
"""

from __future__ import annotations

import argparse
import json
import time
import warnings
from pathlib import Path
from typing import Any

import numpy as np
from shapely.geometry import Point

import rta.highway as rh
from rta.highway.idm_mobil import IdmMobil
from rta.highway.network_shield import NetworkShield
from rta.road_network import NetworkRoad

ENVS = ("merge-v0", "roundabout-v0")
ROWS = ("shielded throttle", "shielded random", "throttle", "random", "highway-env IDM ego")


def _episode(name: str, row: str, seed: int, steps: int) -> dict[str, Any]:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        env = rh.make(name, seed=seed)
        shield = NetworkShield(env) if row.startswith("shielded") else None
        if shield is not None:
            shield.reset(seed=seed)
        elif row.startswith("highway-env"):
            IdmMobil(target_speed_mps=float(env.unwrapped.vehicle.speed)).attach(env)
    base = env.unwrapped
    road = shield.monitor.road if shield is not None else NetworkRoad.from_env(env)
    rng = np.random.default_rng(seed)
    out = {"crashed": False, "moving_crash": False, "off_road": 0, "speeds": [], "distance_m": 0.0, "ac": 0,
           "decisions": 0, "decision_ms": [], "env_ms": []}
    for _ in range(steps):
        ego = base.vehicle
        action = rng.uniform(-1.0, 1.0, 2) if row.endswith("random") else np.array([1.0, 0.0])
        p0, moving = np.array(ego.position, float), abs(float(ego.speed)) > 1e-6
        t0 = time.perf_counter()
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            if shield is not None:
                _, _, term, trunc, info = shield.step(action)
            else:
                _, _, term, trunc, info = env.step(action)
        total_ms = 1e3 * (time.perf_counter() - t0)
        ego = base.vehicle
        if shield is not None:
            r = info["rta"]
            out["decisions"] += 1
            out["ac"] += r["source"] == "ac"
            out["decision_ms"].append(r["decision_ms"])
            out["env_ms"].append(total_ms - r["decision_ms"])
        else:
            out["env_ms"].append(total_ms)
        out["speeds"].append(float(ego.speed))
        out["distance_m"] += float(np.linalg.norm(np.array(ego.position, float) - p0))
        out["off_road"] += not road.drivable_outer.contains(Point(float(ego.position[0]), float(ego.position[1])))
        if ego.crashed:
            out["crashed"], out["moving_crash"] = True, moving
        if term or trunc or ego.crashed:
            break
    env.close()
    return out


def _row(eps: list[dict[str, Any]]) -> dict[str, Any]:
    dm = [x for e in eps for x in e["decision_ms"]]
    em = [x for e in eps for x in e["env_ms"]]
    dec = sum(e["decisions"] for e in eps)
    return {"episodes": len(eps), "collisions": sum(e["crashed"] for e in eps),
            "collisions_ego_moving": sum(e["moving_crash"] for e in eps),
            "off_road_steps": sum(e["off_road"] for e in eps),
            "steps": sum(len(e["speeds"]) for e in eps),
            "mean_speed_mps": float(np.mean([s for e in eps for s in e["speeds"]])),
            "distance_m": float(np.mean([e["distance_m"] for e in eps])),
            "ac_share": (sum(e["ac"] for e in eps) / dec) if dec else None,
            "decision_ms_median": float(np.median(dm)) if dm else None,
            "decision_ms_p99": float(np.percentile(dm, 99)) if dm else None,
            "env_ms_median": float(np.median(em)) if em else None}


def _markdown(table: dict[str, dict[str, dict[str, Any]]], episodes: int, steps: int) -> str:
    head = ("| environment | ego | collisions [ego moving] | steps off the drivable area | mean speed m/s | "
            "distance m | AC share | decision ms median / p99 | env step ms |")
    lines = [f"{episodes} episodes x up to {steps} steps per row", "", head, "|" + " --- |" * 9]
    for env, rows in table.items():
        for row, r in rows.items():
            share = "-" if r["ac_share"] is None else f"{100 * r['ac_share']:.0f} %"
            dt = ("-" if r["decision_ms_median"] is None
                  else f"{r['decision_ms_median']:.0f} / {r['decision_ms_p99']:.0f}")
            lines.append(f"| {env} | {row} | {r['collisions']} [{r['collisions_ego_moving']}] | "
                         f"{r['off_road_steps']} of {r['steps']} | {r['mean_speed_mps']:.1f} | {r['distance_m']:.0f} | "
                         f"{share} | {dt} | {r['env_ms_median']:.0f} |")
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--episodes", type=int, default=20)
    ap.add_argument("--steps", type=int, default=40)
    ap.add_argument("--envs", nargs="+", default=list(ENVS))
    ap.add_argument("--out", type=Path, default=Path("out/any_road"))
    a = ap.parse_args(argv)
    if a.episodes < 1 or a.steps < 1:
        ap.error(f"expected --episodes and --steps >= 1, got {a.episodes} and {a.steps}")
    table: dict[str, dict[str, dict[str, Any]]] = {}
    for name in a.envs:
        table[name] = {}
        for row in ROWS:
            table[name][row] = _row([_episode(name, row, seed, a.steps) for seed in range(a.episodes)])
            print(name, row, table[name][row], flush=True)
    a.out.mkdir(parents=True, exist_ok=True)
    (a.out / "any_road_table.json").write_text(json.dumps(
        {"episodes": a.episodes, "steps": a.steps, "table": table}, indent=2) + "\n")
    (a.out / "any_road_table.md").write_text(_markdown(table, a.episodes, a.steps))
    print(_markdown(table, a.episodes, a.steps))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
