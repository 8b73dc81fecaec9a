"""The premises of the other vehicles' model over Table I episodes: per premise, the largest use
of its declared bound (1.0 = at the bound; above 1 = a violation), measured on highway-env's
own vehicles while ORCA-Drive drives the ego.

    python benchmarks/conformance_bench.py [--densities 1,1.5,2] [--seeds 0-5] [--steps 200] [--json PATH]

Per policy step and other vehicle (the prediction of ``rta.spec.prediction`` one period before):

* ``reverse_speed``: the lowest speed / ``-reverse_speed_max_mps``;
* ``direction``: ``|heading + beta|`` at every sub-step, as ``Vehicle.step`` integrates it (recorded
  by wrapping each vehicle's ``step``) / ``reach.motion_direction_max_rad`` from the heading at the
  decision and the lowest speed since;
* ``x_lower`` / ``x_upper``: how far into the predicted x range the observed centre came, as
  ``1 - slack / range`` (above 1: outside);
* ``premise_check``: the runtime premise check's violations by premise (``rta.spec.premises``).
"""

from __future__ import annotations

import argparse
import json
import math
from collections import Counter
from typing import Any

import numpy as np
from highway_env.vehicle.kinematics import Vehicle

from reach.occupancy import motion_direction_max_rad
from rta.controllers import ActuatorLimits, OrcaDrive
from rta.highway import make_env
from rta.highway.adapter import world_from_env
from rta.spec import Assumptions, SafetySpec, premises
from rta.spec.prediction import predict_others
from rta.world import WorldSet


def _seeds(text: str) -> list[int]:
    a, _, b = text.partition("-")
    return list(range(int(a), int(b) + 1)) if b else [int(a)]


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--densities", default="1,1.5,2")
    ap.add_argument("--seeds", default="0-5")
    ap.add_argument("--steps", type=int, default=200)
    ap.add_argument("--json", default=None)
    args = ap.parse_args(argv)
    A, spec, lim = Assumptions(), SafetySpec(), ActuatorLimits()
    use = {"reverse_speed": 0.0, "direction": 0.0, "x_lower": 0.0, "x_upper": 0.0}
    where: dict[str, object] = {}
    counts: Counter[str] = Counter()
    decisions = 0
    for d in [float(x) for x in args.densities.split(",")]:
        for seed in _seeds(args.seeds):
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
            for k in range(args.steps):
                ws = WorldSet.around(world)
                pred = predict_others(ws, spec, A, np.array([0.0, 0.5]))
                expected = premises.expect(ws, spec, A, 0.5)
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
                for v in premises.check(expected, new, spec):
                    counts[v.premise] += 1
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
    out = {"benchmark": "conformance", "densities": args.densities, "seeds": args.seeds, "decisions": decisions,
           "largest_use": {k: round(v, 4) for k, v in use.items()}, "where (density, seed, step, vehicle)": where,
           "premise_check_violations": dict(counts)}
    print(json.dumps(out, indent=2, default=str))
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(out, fh, indent=1, default=str)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
