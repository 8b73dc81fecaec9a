"""The network prediction's conformance campaign on highway-env's own vehicles (used by
``tests/rta/test_network_prediction.py``): every vehicle's true footprint at every simulation step
of each window inside the occupancy predicted at the window's start."""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import numpy as np
from shapely.geometry import Polygon
from shapely.prepared import prep

import rta.highway as rh
from rta.highway.network_world import network_vehicles
from rta.road_network import NetworkRoad
from rta.spec.network_premises import check, expect
from rta.spec.network_prediction import NetworkBounds, footprint_corners, predict_on_network_detail

TIMES = (0.0, 0.5, 1.0, 1.5, 2.0)


def campaign(name: str, seed: int, policy_steps: int, *, bounds: NetworkBounds | None = None,
             hook: Callable[[Any, int], None] | None = None, times: tuple[float, ...] = TIMES,
             config: dict | None = None, setup: Callable[[Any], None] | None = None) -> dict[str, Any]:
    """Run ``name`` (meta-actions, IDLE ego) for ``policy_steps``; ``setup(env)`` once before the
    first observation, ``hook(env, k)`` before each simulation step ``k``. Returns the counts (``outside``:
    footprints outside; ``reported``: those the runtime check :func:`rta.spec.network_premises.check`
    named, ``kinds`` by premise) and widths (``area`` per window, ``lateral``: the extent across the
    heading at the prediction)."""
    b = bounds or NetworkBounds()
    env = rh.make(name, action="meta", seed=seed, config=config)
    u = env.unwrapped
    f = int(u.config["simulation_frequency"])
    dt = 1.0 / f
    road = NetworkRoad.from_env(env)
    snaps: list[dict[int, Any]] = []
    count = [0]
    orig = u.road.step

    def step(dt_: float) -> None:
        if hook is not None:
            hook(env, count[0])
        orig(dt_)
        count[0] += 1
        snaps.append({v.vehicle_id: v for v in network_vehicles(env)})

    if setup is not None:
        setup(env)
    snaps.append({v.vehicle_id: v for v in network_vehicles(env)})
    u.road.step = step
    for _ in range(policy_steps):
        _, _, term, trunc, _ = env.step(1)
        if term or trunc:
            break
    env.close()
    res: dict[str, Any] = {"checked": 0, "outside": 0, "reported": 0, "kinds": {}, "crash_in_window": 0,
                           "crash_outside": 0, "crash_reported": 0, "area": [], "extent_rate": [], "lateral": [],
                           "worst": None}
    H = int(round(times[-1] * f))
    for k0 in range(0, len(snaps) - 1, f):
        now = list(snaps[k0].values())
        exp = expect(now, road, times, predict_on_network_detail(now, road, b, times))
        for v, det in zip(now, exp.windows):
            wins = [w for w, _ in det]
            preps = [prep(w) for w in wins]
            for j in range(1, H + 1):
                if k0 + j >= len(snaps) or v.vehicle_id not in snaps[k0 + j]:
                    break
                w = snaps[k0 + j][v.vehicle_id]
                tj = j * dt
                k = min(int(np.searchsorted(times, tj - 1e-9)) - 1, len(wins) - 1)
                k = max(k, 0)
                fp = Polygon(footprint_corners(w.x_m, w.y_m, w.heading_rad, w.length_m, w.width_m))
                inside = preps[k].covers(fp)
                rep = [] if inside else [x for x in check(exp, [w], elapsed_s=tj) if x.vehicle == w.vehicle_id]
                if w.crashed and not v.crashed:
                    res["crash_in_window"] += 1
                    res["crash_outside"] += int(not inside)
                    res["crash_reported"] += int(bool(rep))
                    continue
                res["checked"] += 1
                if not inside:
                    res["outside"] += 1
                    res["reported"] += int(bool(rep))
                    for x in rep:
                        res["kinds"][x.premise] = res["kinds"].get(x.premise, 0) + 1
                    gap = fp.difference(wins[k]).area
                    if res["worst"] is None or gap > res["worst"][0]:
                        res["worst"] = (gap, name, seed, k0, v.vehicle_id, j, v, w)
            n = np.array([-math.sin(v.heading_rad), math.cos(v.heading_rad)])
            for k, w in enumerate(wins):
                res["area"].append(w.area)
                if not v.crashed:
                    res["extent_rate"].append((k, w.area))
                    xy = np.vstack([np.asarray(g.exterior.coords) for g in getattr(w, "geoms", [w])])
                    res["lateral"].append((k, float(np.ptp(xy @ n))))
    return res
