"""Compute a flowpipe of highway-env's bicycle and draw it with sampled trajectories.

    python examples/reach_sets.py [OUT.png]

Every sub-step's (x, y) projection is drawn; black lines are trajectories of highway-env's
own ``Vehicle`` from the initial box under bang-bang inputs. A sound set contains them all.
"""

import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
from highway_env.vehicle.kinematics import Vehicle

import reach
from reach.plotting import plot_flowpipe_xy

params = reach.BicycleParams.table2()  # accel +-5 m/s^2, steering +-pi/6
initial = reach.Interval.from_center_radius([0.0, 0.0, 0.0, 20.0], [0.5, 0.2, 0.02, 0.5])
inputs = reach.Interval([-2.0, -0.05], [2.0, 0.05])  # (accel_mps2, steering_rad), held per 0.5 s
fp = reach.reach_bicycle(initial, inputs, periods=4, params=params)  # 4 x 5 sub-steps of 0.1 s

rng = np.random.default_rng(0)
runs = []
for i in range(200):
    x0 = initial.vertices()[i % 16]
    v = Vehicle(None, x0[:2].copy(), x0[2], x0[3])
    traj = [x0]
    for _ in range(4):
        a, d = inputs.vertices()[rng.integers(4)]
        v.act({"acceleration": a, "steering": d})
        for _ in range(5):
            v.step(0.1)
            traj.append([*v.position, v.heading, v.speed])
    runs.append(traj)
runs = np.array(runs)
escapes = sum(int((~fp.step_sets[j].contains_points(runs[:, j])).sum()) for j in range(runs.shape[1]))
print(f"{len(fp.step_sets)} step sets, final set has {fp.final_set.num_generators} generators; escapes: {escapes}")

fig, ax = plt.subplots(figsize=(9, 4))
plot_flowpipe_xy(ax, fp, runs)
ax.set_title("R(S0, U, k*0.1 s), k = 0..20, with highway-env trajectories")
out = sys.argv[1] if len(sys.argv) > 1 else "reach_sets.png"
fig.savefig(out, dpi=130)
print("wrote", out)
