"""The other vehicles' premises measured on highway-env's own vehicles, over Table I episodes in
which ORCA-Drive drives the ego.

    python -m rta.highway.conformance premises [--densities 1,1.5,2] [--seeds 0-5] [--steps 200] [--json PATH]
    python -m rta.highway.conformance leader-braking [--densities 1,1.5,2] [--seeds 0-9] [--steps 200] [--json PATH]

:func:`premise_use`: per premise, the largest use of its declared bound (1.0 = at the bound;
above 1 = a violation). Per policy step and other vehicle (the prediction of
``rta.spec.prediction`` one period before):

* ``reverse_speed``: the lowest speed / ``-reverse_speed_max_mps``;
* ``direction``: ``|heading + beta|`` at every sub-step, as ``Vehicle.step`` integrates it (recorded
  by wrapping each vehicle's ``step``) / ``reach.motion_direction_max_rad`` from the heading at the
  decision and the lowest speed since;
* ``x_lower`` / ``x_upper``: how far into the predicted x range the observed centre came, as
  ``1 - slack / range`` (above 1: outside);
* ``premise_check``: the runtime premise check's violations by premise (``rta.spec.premises``).

:func:`leader_braking`: how hard the traffic brakes, and why — the measured use of the premise
that any other vehicle may brake at 6 m/s² (IDM's ``ACC_MAX``), which the monitor's leader check
rests on (the backup brakes at 5 m/s²). Every other vehicle's ``step`` is wrapped to record, per
sub-step, the acceleration it applied (``(v' - v) / dt``), whether it was crashed, the vehicle
ahead of it in its lane (highway-env's ``neighbour_vehicles``), the bumper gap and time gap to
it, and whether that vehicle ahead changed within the last 2 s (a cut-in, or the vehicle's own
lane change). Reported: the share of sub-steps braking harder than 3 / 4.5 / 5 / 5.9 m/s², the
hardest braking by time-gap bin, and the causes of the hard-braking sub-steps (< -4.5 m/s²),
for every vehicle, for every vehicle after the first 5 s (the spawn's close spacing makes the
traffic brake at once), and for the ego's leader (the vehicle right ahead of the ego in its
lane), over the whole episode and after its first 5 s.
"""

from __future__ import annotations

import argparse
import json
import math
from collections import Counter, defaultdict
from typing import Any

import numpy as np
from highway_env.vehicle.kinematics import Vehicle

from reach.occupancy import motion_direction_max_rad
from rta.constants import POLICY_PERIOD_S, SIMULATION_FREQUENCY_HZ, SUBSTEPS_PER_PERIOD
from rta.controllers import ActuatorLimits, OrcaDrive
from rta.highway import make_env
from rta.highway.adapter import world_from_env
from rta.spec import Assumptions, SafetySpec, premises
from rta.spec.prediction import predict_others
from rta.world import WorldSet

__all__ = ["premise_use", "leader_braking", "main"]

DT = 1.0 / SIMULATION_FREQUENCY_HZ  # one simulation sub-step
GAP_BINS_S = (0.5, 1.0, 1.5, 2.0, 3.0, float("inf"))
THRESHOLDS = (3.0, 4.5, 5.0, 5.9)


def _seeds(text: str) -> list[int]:
    a, _, b = text.partition("-")
    return list(range(int(a), int(b) + 1)) if b else [int(a)]


def premise_use(densities: str = "1,1.5,2", seeds: str = "0-5", steps: int = 200) -> dict[str, Any]:
    """The largest use of each premise's bound (see the module docstring)."""
    A, spec, lim = Assumptions(), SafetySpec(), ActuatorLimits()
    use = {"reverse_speed": 0.0, "direction": 0.0, "x_lower": 0.0, "x_upper": 0.0}
    where: dict[str, object] = {}
    counts: Counter[str] = Counter()
    decisions = 0
    for d in [float(x) for x in densities.split(",")]:
        for seed in _seeds(seeds):
            env = make_env(d, seed=seed)
            bc = OrcaDrive()
            world = world_from_env(env)
            # the direction of motion at every sub-step, as highway-env integrates it
            # (Vehicle.step: position += v (cos, sin)(heading + beta), before the heading update)
            motion: dict[int, list[tuple[float, float]]] = {}
            base0 = env.unwrapped

            def recorder(vehicle: Vehicle, rec: dict[int, list[tuple[float, float]]] = motion) -> Any:
                orig = vehicle.step  # the bound method (IDMVehicle.step advances its timer)

                def step(dt: float) -> None:
                    beta = math.atan(0.5 * math.tan(float(vehicle.action.get("steering", 0.0))))
                    rec.setdefault(id(vehicle), []).append((abs(float(vehicle.heading) + beta), float(vehicle.speed)))
                    orig(dt)

                return step

            for v in base0.road.vehicles:
                if v is not base0.vehicle:
                    v.step = recorder(v)
            for k in range(steps):
                ws = WorldSet.around(world)
                pred = predict_others(ws, spec, A, np.array([0.0, POLICY_PERIOD_S]))
                expected = premises.expect(ws, spec, A, POLICY_PERIOD_S)
                base = env.unwrapped
                others = [v for v in base.road.vehicles if v is not base.vehicle]
                motion.clear()
                _, _, term, trunc, _ = env.step(lim.to_action(*bc.command(world)))
                for i, v in enumerate(others):
                    if world.others[i].crashed:
                        continue
                    v_low = world.others[i].speed_mps
                    for direction, speed in motion.get(id(v), []):
                        v_low = min(v_low, speed)
                        bound = float(motion_direction_max_rad(max(v_low, 0.0), pred.bounds[i],
                                                               heading_now_rad=world.others[i].heading_rad))
                        r = direction / bound if bound > 0 else 0.0
                        if r > use["direction"]:
                            use["direction"], where["direction"] = r, (d, seed, k, i)
                new = world_from_env(env)
                decisions += 1
                for viol in premises.check(expected, new, spec):
                    counts[viol.premise] += 1
                if len(new.others) == len(world.others):
                    for i, o in enumerate(new.others):
                        lo, hi = pred.centre_lo[i, 1, 0], pred.centre_hi[i, 1, 0]
                        rng = max(hi - lo, 1e-9)
                        for key, slack in (("x_lower", o.x_m - lo), ("x_upper", hi - o.x_m)):
                            r = 1.0 - slack / rng
                            if r > use[key]:
                                use[key], where[key] = r, (d, seed, k, i)
                        if o.speed_mps < 0 and -o.speed_mps / A.reverse_speed_max_mps > use["reverse_speed"]:
                            use["reverse_speed"], where["reverse_speed"] = (
                                -o.speed_mps / A.reverse_speed_max_mps,
                                (d, seed, k, i),
                            )
                world = new
                if term or trunc:
                    break
            env.close()
    return {"benchmark": "conformance", "densities": densities, "seeds": seeds, "decisions": decisions,
            "largest_use": {k: round(v, 4) for k, v in use.items()}, "where (density, seed, step, vehicle)": where,
            "premise_check_violations": dict(counts)}


def _bin(t_gap: float) -> str:
    lo = 0.0
    for hi in GAP_BINS_S:
        if t_gap < hi:
            return f"[{lo:g}, {hi:g}) s"
        lo = hi
    return "inf"


def leader_braking(densities: str = "1,1.5,2", seeds: str = "0-9", steps: int = 200) -> dict[str, Any]:
    """How hard the other vehicles brake, and why (see the module docstring)."""
    lim = ActuatorLimits()
    groups = ("all", "all_after_5s", "ego_leader", "ego_leader_after_5s")
    after_5s = 5 * SIMULATION_FREQUENCY_HZ  # sub-steps
    window = 2 * SIMULATION_FREQUENCY_HZ + 1  # the front vehicle over the last 2 s, this sub-step included
    n = dict.fromkeys(groups, 0)
    harder: dict[str, Counter[float]] = {g: Counter() for g in groups}
    hardest_by_gap: dict[str, dict[str, float]] = {g: defaultdict(float) for g in groups}
    causes: dict[str, Counter[str]] = {g: Counter() for g in groups}
    hardest: dict[str, Any] = {g: None for g in groups}
    for d in [float(x) for x in densities.split(",")]:
        for seed in _seeds(seeds):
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
                    changed = len(set(hist[-window:])) > 1
                    for g in groups:
                        if (g.startswith("ego_leader") and vehicle is not state["ego_leader"]) or (
                                g.endswith("after_5s") and state["t"] < after_5s):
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
            for _ in range(steps):
                ego = base.vehicle
                state["ego_leader"], _ = base.road.neighbour_vehicles(ego, ego.lane_index)
                _, _, term, trunc, _ = env.step(lim.to_action(*bc.command(world)))
                state["t"] += SUBSTEPS_PER_PERIOD
                world = world_from_env(env)
                if term or trunc:
                    break
            env.close()
    out: dict[str, Any] = {"benchmark": "leader_braking", "densities": densities, "seeds": seeds, "steps": steps}
    for g in groups:
        out[g] = {
            "substeps": n[g],
            "share_braking_harder_than_mps2": {f"{t:g}": round(harder[g][t] / max(n[g], 1), 6) for t in THRESHOLDS},
            "hardest_braking_by_time_gap_to_own_leader": {k: round(v, 3) for k, v in sorted(hardest_by_gap[g].items())},
            "hard_braking_causes (< -4.5 m/s²)": dict(causes[g]),
            "hardest": hardest[g],
        }
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m rta.highway.conformance", description=__doc__.splitlines()[0])
    sub = ap.add_subparsers(dest="what", required=True)
    for name, seeds, helptext in (("premises", "0-5", "the largest use of each premise's bound"),
                                  ("leader-braking", "0-9", "how hard the traffic brakes, and why")):
        p = sub.add_parser(name, help=helptext)
        p.add_argument("--densities", default="1,1.5,2")
        p.add_argument("--seeds", default=seeds)
        p.add_argument("--steps", type=int, default=200)
        p.add_argument("--json", default=None)
    args = ap.parse_args(argv)
    run = premise_use if args.what == "premises" else leader_braking
    out = run(args.densities, args.seeds, args.steps)
    print(json.dumps(out, indent=2, default=str))
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(out, fh, indent=1, default=str)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
