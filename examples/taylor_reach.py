"""Taylor-model reachability over 4 s, against the zonotope and highway-env's own vehicle.

    python examples/taylor_reach.py [OUT.png] [--degree 3]

The steering box +-0.05 rad spreads the heading by +-1 rad in 4 s; the zonotope's (x, y)
projection is then a large rectangle, while the Taylor-model set keeps ``v * theta`` and
``theta ** 2`` and its outer polygon (64 sound support bounds) follows the samples. The black
dots are the final states of highway-env's ``Vehicle`` from every initial-box vertex under
random bang-bang inputs per period and under each constant input corner.
"""

import argparse
import itertools
import time

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
from highway_env.vehicle.kinematics import Vehicle
from shapely.geometry import MultiPoint

import reach

ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
ap.add_argument("out", nargs="?", default="taylor_reach.png")
ap.add_argument("--degree", type=int, default=3)
args = ap.parse_args()

params = reach.BicycleParams.table2()
initial = reach.Interval.from_center_radius([0.0, 0.0, 0.0, 20.0], [0.5, 0.2, 0.02, 0.5])
inputs = reach.Interval([-2.0, -0.05], [2.0, 0.05])
periods = 8

t0 = time.perf_counter()
tp = reach.reach_bicycle_taylor(initial, inputs, periods, params=params, degree=args.degree)
poly = tp.final_set.outer_polygon((0, 1), directions=64)
t_taylor = time.perf_counter() - t0
zono = reach.reach_bicycle(initial, inputs, periods, params=params).final_set.to_polygon((0, 1))

rng = np.random.default_rng(0)
corners = inputs.vertices()
plans = [np.tile(c, (periods, 1)) for c in corners] + [corners[rng.integers(4, size=periods)] for _ in range(150)]
finals = []
for x0, plan in itertools.product(initial.vertices(), plans):
    v = Vehicle(None, x0[:2].copy(), x0[2], x0[3])
    for a, d in plan:
        v.act({"acceleration": float(a), "steering": float(d)})
        for _ in range(5):
            v.step(0.1)
    finals.append(v.position.copy())
finals = np.array(finals)
inside = poly.buffer(1e-9).contains(MultiPoint([tuple(p) for p in finals]))
print(f"Taylor models (degree {args.degree}, {tp.factors} factors): {t_taylor:.1f} s; "
      f"(x, y) area {poly.area:.0f} m^2 against the zonotope's {zono.area:.0f} m^2; "
      f"all {len(finals)} highway-env final states inside: {inside}")

fig, ax = plt.subplots(figsize=(8, 6))
ax.plot(*zono.exterior.xy, "tab:red", label="zonotope (reach_bicycle)")
ax.plot(*poly.exterior.xy, "tab:blue", label=f"Taylor models, degree {args.degree} (outer polygon)")
ax.plot(finals[:, 0], finals[:, 1], "k.", ms=1.5, label="highway-env Vehicle")
ax.set_xlabel("x (m)")
ax.set_ylabel("y (m)")
ax.set_title("(x, y) at t = 4 s: steering +-0.05 rad, accel +-2 m/s^2")
ax.legend(loc="upper left", fontsize=8)
ax.set_aspect("equal")
fig.savefig(args.out, dpi=130)
print("wrote", args.out)
if not inside:
    raise SystemExit(1)
