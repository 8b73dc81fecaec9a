"""How hard highway-env's own vehicles brake in the Table II scenario, and why: the measured
use of the premise that any other vehicle may brake at 6 m/s² (IDM's ``ACC_MAX``), which the
monitor's leader check rests on (the backup brakes at 5 m/s²).

    python benchmarks/leader_braking.py [--densities 1,1.5,2] [--seeds 0-9] [--steps 200] [--json PATH]

ORCA-Drive drives the ego. Every other vehicle's ``step`` is wrapped to record, per 0.1 s
sub-step, the acceleration it applied (``(v' - v) / dt``), whether it was crashed, the vehicle
ahead of it in its lane (highway-env's ``neighbour_vehicles``), the bumper gap and time gap to
it, and whether that vehicle ahead changed within the last 2 s (a cut-in, or the vehicle's own
lane change). Reported: the share of sub-steps braking harder than 3 / 4.5 / 5 / 5.9 m/s², the
hardest braking by time-gap bin, and the causes of the hard-braking sub-steps (< -4.5 m/s²),
for every vehicle, for every vehicle after the first 5 s (the spawn's close spacing makes the
traffic brake at once), and for the ego's leader (the vehicle right ahead of the ego in its lane),
over the whole episode and after its first 5 s.
"""

from __future__ import annotations

import argparse
import json
from collections import Counter, defaultdict
from typing import Any

from highway_env.vehicle.kinematics import Vehicle

from rta.controllers import ActuatorLimits, OrcaDrive
from rta.highway import make_env
from rta.highway.adapter import world_from_env

DT = 0.1
GAP_BINS_S = (0.5, 1.0, 1.5, 2.0, 3.0, float("inf"))
THRESHOLDS = (3.0, 4.5, 5.0, 5.9)


def _seeds(text: str) -> list[int]:
    a, _, b = text.partition("-")
    return list(range(int(a), int(b) + 1)) if b else [int(a)]


def _bin(t_gap: float) -> str:
    lo = 0.0
    for hi in GAP_BINS_S:
        if t_gap < hi:
            return f"[{lo:g}, {hi:g}) s"
        lo = hi
    return "inf"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--densities", default="1,1.5,2")
    ap.add_argument("--seeds", default="0-9")
    ap.add_argument("--steps", type=int, default=200)
    ap.add_argument("--json", default=None)
    args = ap.parse_args(argv)
    lim = ActuatorLimits()
    groups = ("all", "all_after_5s", "ego_leader", "ego_leader_after_5s")
    n = dict.fromkeys(groups, 0)
    harder = {g: Counter() for g in groups}
    hardest_by_gap: dict[str, dict[str, float]] = {g: defaultdict(float) for g in groups}
    causes = {g: Counter() for g in groups}
    hardest: dict[str, Any] = {g: None for g in groups}
    for d in [float(x) for x in args.densities.split(",")]:
        for seed in _seeds(args.seeds):
            env = make_env(d, seed=seed)
            base = env.unwrapped
            bc = OrcaDrive()
            world = world_from_env(env)
            state: dict[str, Any] = {"ego_leader": None, "t": 0, "base": base, "d": d, "seed": seed,
                                     "front_hist": defaultdict(list)}  # the front vehicle per sub-step

            def wrap(vehicle: Vehicle, state: dict[str, Any] = state) -> Any:
                orig = vehicle.step

                def step(dt: float) -> None:
                    v0, crashed = float(vehicle.speed), bool(vehicle.crashed)
                    front, _ = state["base"].road.neighbour_vehicles(vehicle, vehicle.lane_index)
                    orig(dt)
                    a = (float(vehicle.speed) - v0) / dt
                    hist = state["front_hist"][id(vehicle)]
                    hist.append(id(front) if front is not None else None)
                    if front is not None:
                        gap = float(front.position[0] - vehicle.position[0]) - (front.LENGTH + vehicle.LENGTH) / 2
                        t_gap = gap / max(v0, 0.1)
                    else:
                        gap, t_gap = float("inf"), float("inf")
                    recent = hist[-21:]
                    changed = len(set(recent)) > 1
                    for g in groups:
                        if (g.startswith("ego_leader") and vehicle is not state["ego_leader"]) or (
                                g.endswith("after_5s") and state["t"] < 50):
                            continue
                        n[g] += 1
                        for thr in THRESHOLDS:
                            if a < -thr:
                                harder[g][thr] += 1
                        b = _bin(t_gap)
                        hardest_by_gap[g][b] = max(hardest_by_gap[g][b], -a)
                        if a < -4.5:
                            why = ("crashed" if crashed else "front changed in the last 2 s" if changed
                                   else "no vehicle ahead" if front is None else "following (same front for 2 s)")
                            causes[g][why] += 1
                        if hardest[g] is None or -a > hardest[g]["decel_mps2"]:
                            hardest[g] = {"decel_mps2": round(-a, 3), "density": state["d"], "seed": state["seed"],
                                          "substep": state["t"], "speed_mps": round(v0, 2), "crashed": crashed,
                                          "gap_m": round(gap, 2), "time_gap_s": round(t_gap, 2),
                                          "front_changed_2s": changed}
                return step

            for v in base.road.vehicles:
                if v is not base.vehicle:
                    v.step = wrap(v)
            for _ in range(args.steps):
                ego = base.vehicle
                state["ego_leader"], _ = base.road.neighbour_vehicles(ego, ego.lane_index)
                _, _, term, trunc, _ = env.step(lim.to_action(*bc.command(world)))
                state["t"] += 5
                world = world_from_env(env)
                if term or trunc:
                    break
            env.close()
    out: dict[str, Any] = {"benchmark": "leader_braking", "densities": args.densities, "seeds": args.seeds,
                           "steps": args.steps}
    for g in groups:
        out[g] = {
            "substeps": n[g],
            "share_braking_harder_than_mps2": {f"{t:g}": round(harder[g][t] / max(n[g], 1), 6) for t in THRESHOLDS},
            "hardest_braking_by_time_gap_to_own_leader": {k: round(v, 3) for k, v in sorted(hardest_by_gap[g].items())},
            "hard_braking_causes (< -4.5 m/s²)": dict(causes[g]),
            "hardest": hardest[g],
        }
    print(json.dumps(out, indent=2))
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(out, fh, indent=1)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
