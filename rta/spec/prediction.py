"""The other vehicles predicted once per world set: centre boxes, footprint boxes and speed
ranges at given times, under :class:`~rta.spec.assumptions.Assumptions`.

One prediction serves every spec check of a decision, the monitor's world boxes for an AC's
``command_set`` and the runtime premise check (:mod:`rta.spec.premises`). Per vehicle:

* its **band** (:meth:`SafetySpec.y_band`): a lane-keeping vehicle's lane (plus blind lanes);
  a changing vehicle's two bracketing lanes and the lane its heading points to (an aborted
  change, or a new decision past the midline);
* its **kinematic bound** (``reach.other_vehicle_reach_bounds``): acceleration in
  ``[accel_min, accel_max]``, speed ``>= 0``, motion along ``heading + beta`` with the slip of
  highway-env's ``steering_control``; a crashed vehicle by ``a = -v``;
* the **chain bound**: a vehicle may run into a vehicle ahead of it in its band, or back away
  from one standing close (IDM reverses below its jam distance): its centre stays above the
  lowest position any vehicle ahead in its band has reached so far, less
  ``chain_gap_max_m`` (measured: 12.15 m over reversing chains). Vehicles are processed from
  the front, so the bound composes along the chain (sound by induction, given each link);
* speeds in ``[-reverse_speed_max, ...]`` for a vehicle with someone ahead in its band.

Every bound is an over-approximation under the assumptions (docs/assumptions.md).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from reach.occupancy import OtherVehicleBounds, other_vehicle_footprint_pad, other_vehicle_reach_bounds
from rta.spec.assumptions import Assumptions
from rta.world import WorldSet

if TYPE_CHECKING:
    from rta.spec.safety import SafetySpec

__all__ = ["OthersPrediction", "predict_others"]


@dataclass(frozen=True)
class OthersPrediction:
    """Predicted boxes of every other vehicle at ``times_s`` (index ``i`` = ``world.others[i]``).

    Attributes:
        times_s: shape (T,), relative to the decision.
        centre_lo, centre_hi: shape (n, T, 2): the centre's (x, y) box.
        occ_lo, occ_hi: shape (n, T, 2): the footprint's box.
        speed_lo, speed_hi: shape (n, T).
        bands: the centre band (y_lo, y_hi) of each vehicle.
        changing: whether each vehicle was taken as changing lanes.
        bounds: the reach-level bounds of each vehicle.
    """

    times_s: np.ndarray
    centre_lo: np.ndarray
    centre_hi: np.ndarray
    occ_lo: np.ndarray
    occ_hi: np.ndarray
    speed_lo: np.ndarray
    speed_hi: np.ndarray
    bands: tuple[tuple[float, float], ...]
    changing: tuple[bool, ...]
    bounds: tuple[OtherVehicleBounds, ...]


def predict_others(world_set: WorldSet, spec: SafetySpec, assumptions: Assumptions, times_s: np.ndarray, *,
                   blind_lanes: frozenset[int] = frozenset(), blind_mask: np.ndarray | None = None) -> OthersPrediction:
    """Predict every other vehicle of ``world_set`` at ``times_s`` (see the module docstring).

    Args:
        world_set: the measured world with its error boxes.
        spec, assumptions: the road and the model.
        times_s: increasing times >= 0 relative to the decision.
        blind_lanes: lanes a lane-keeping vehicle may change into unseen
            (:meth:`SafetySpec.blind_lanes`), applied to the vehicles where ``blind_mask``.
    """
    A = assumptions
    world = world_set.nominal
    t = np.asarray(times_s, dtype=float).reshape(-1)
    n, T = len(world.others), t.shape[0]
    pe = max(world_set.position_error_m, A.position_error_m)
    se = max(world_set.speed_error_mps, A.speed_error_mps)
    c_lo = np.empty((n, T, 2))
    c_hi = np.empty((n, T, 2))
    o_lo = np.empty((n, T, 2))
    o_hi = np.empty((n, T, 2))
    v_lo = np.empty((n, T))
    v_hi = np.empty((n, T))
    bands: list[tuple[float, float]] = [(0.0, 0.0)] * n
    changing: list[bool] = [False] * n
    bnds: list[OtherVehicleBounds | None] = [None] * n
    for i, o in enumerate(world.others):
        blind = blind_lanes if (blind_mask is None or bool(blind_mask[i])) else frozenset()
        band, ch = spec.y_band(o, A, blind)
        bands[i], changing[i] = band, ch
    # the chain: vehicles ahead first; a vehicle's lowest x so far, less the chain gap, bounds
    # every vehicle behind it in an overlapping band
    order = sorted(range(n), key=lambda i: -world.others[i].x_m)
    lane_lo = np.array([bands[i][0] - world.others[i].width_m / 2 for i in range(n)])
    lane_hi = np.array([bands[i][1] + world.others[i].width_m / 2 for i in range(n)])
    x0 = np.array([o.x_m for o in world.others])
    low_so_far = np.full((n, T), np.inf)
    done = np.zeros(n, dtype=bool)
    # the ego (it never reverses: the monitor limits its braking to a stop) is a vehicle ahead
    # of those behind it, in any lane it may reach: they may back away from it
    ego_x = float(world_set.ego_set.lower[0])
    ego_low = np.full(T, ego_x - A.chain_gap_max_m)
    for i in order:
        o = world.others[i]
        ahead = done & (x0 > o.x_m) & (lane_lo <= lane_hi[i]) & (lane_hi >= lane_lo[i])
        alt = None
        if ahead.any():
            alt = low_so_far[ahead].min(axis=0) - A.chain_gap_max_m
        if world.ego.x_m > o.x_m:
            alt = ego_low if alt is None else np.minimum(alt, ego_low)
        b = A.bounds_for(bands[i], changing[i], o.length_m, o.width_m, crashed=o.crashed, lane_width_m=spec.lane_width_m)
        heading = o.heading_rad if o.crashed else float(np.clip(o.heading_rad, -b.heading_max_rad, b.heading_max_rad))
        lo, hi = other_vehicle_reach_bounds([o.x_m, o.y_m, heading, o.speed_mps], b, t, position_error_m=pe,
                                            speed_error_mps=se, x_lower_alt_m=alt)
        c_lo[i], c_hi[i] = lo, hi
        hx, hy = other_vehicle_footprint_pad(b, o.heading_rad)
        o_lo[i] = lo - np.array([hx, hy])
        o_hi[i] = hi + np.array([hx, hy])
        low_so_far[i] = np.minimum.accumulate(lo[:, 0])
        done[i] = True
        bnds[i] = b
        v0_lo, v0_hi = o.speed_mps - se, o.speed_mps + se
        if o.crashed:
            v_lo[i] = min(v0_lo, 0.0)
            v_hi[i] = max(v0_hi, 0.0)
        else:
            v_lo[i] = np.maximum(v0_lo + A.accel_min_mps2 * t, min(A.speed_min_mps, max(v0_lo, 0.0)))
            if alt is not None:
                v_lo[i] = np.minimum(v_lo[i], -A.reverse_speed_max_mps)  # it may run into or back away
            v_hi[i] = np.maximum(np.minimum(max(A.speed_max_mps, v0_hi), v0_hi + A.accel_max_mps2 * t), v_lo[i])
    return OthersPrediction(times_s=t, centre_lo=c_lo, centre_hi=c_hi, occ_lo=o_lo, occ_hi=o_hi, speed_lo=v_lo,
                            speed_hi=v_hi, bands=tuple(bands), changing=tuple(changing),
                            bounds=tuple(b for b in bnds if b is not None))
