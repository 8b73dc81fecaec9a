"""The attention-PPO's observation, computed from the full world state.

The same function serves training (a wrapper replaces highway-env's observation with it) and
deployment (``AttentionPPO.command(world)``), so the policy sees exactly what the monitor
reads, and its set-valued bound can propagate the map.

Rows: the ego first, then the ``N`` nearest other vehicles (centre distance, behind included),
absent rows all zero. Features (``F = 7``):

* ego:   ``[1, y / 8, (y - y_target) / 4, vx / 20, vy / 20, cos psi, sin psi]``
* other: ``[1, dx / 100, dy / 8, dvx / 20, dvy / 20, cos psi_o, sin psi_o]`` (relative to the ego)
"""

from __future__ import annotations

import math

import numpy as np

from rta.constants import LANE_WIDTH_M
from rta.world import WorldState

__all__ = ["observe", "N_OTHERS", "N_FEATURES", "OBS_SHAPE", "Y_SCALE_M", "V_SCALE_MPS", "OBS_CLIP"]

N_OTHERS = 7
N_FEATURES = 7
OBS_SHAPE = (1 + N_OTHERS, N_FEATURES)
LANE_W = LANE_WIDTH_M  # the lane width of the observation's lateral features
RANGE_M = 100.0  # the others' range, and the scale of their longitudinal offset
#: The scales of the lateral position / offset (``y / 8``, ``dy / 8``) and of the velocity
#: components (``vx / 20``, ``dvx / 20``). Defined only here: the set-valued bound
#: (:mod:`rta.learning.bounds`) imports them, so it always bounds the map the policy sees.
Y_SCALE_M = 8.0
V_SCALE_MPS = 20.0
OBS_CLIP = 5.0  # every feature is clipped to [-OBS_CLIP, OBS_CLIP]


def observe(world: WorldState, target_lane: int = 1) -> np.ndarray:
    """The observation array, shape ``OBS_SHAPE``, float32."""
    ego = world.ego
    out = np.zeros(OBS_SHAPE, dtype=np.float32)
    c, s = math.cos(ego.heading_rad), math.sin(ego.heading_rad)
    evx, evy = ego.speed_mps * c, ego.speed_mps * s
    out[0] = [
        1.0,
        ego.y_m / Y_SCALE_M,
        (ego.y_m - target_lane * LANE_W) / LANE_W,
        evx / V_SCALE_MPS,
        evy / V_SCALE_MPS,
        c,
        s,
    ]
    if world.others:
        d = np.array([math.hypot(o.x_m - ego.x_m, o.y_m - ego.y_m) for o in world.others])
        order = [i for i in np.argsort(d, kind="stable") if d[i] <= RANGE_M][:N_OTHERS]
        for row, i in enumerate(order, start=1):
            o = world.others[i]
            oc, os_ = math.cos(o.heading_rad), math.sin(o.heading_rad)
            out[row] = [
                1.0,
                (o.x_m - ego.x_m) / RANGE_M,
                (o.y_m - ego.y_m) / Y_SCALE_M,
                (o.speed_mps * oc - evx) / V_SCALE_MPS,
                (o.speed_mps * os_ - evy) / V_SCALE_MPS,
                oc,
                os_,
            ]
    return np.clip(out, -OBS_CLIP, OBS_CLIP)
