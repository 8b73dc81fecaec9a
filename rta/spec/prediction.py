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
* the **push**: a vehicle that runs into the one ahead pushes it at most to touching plus
  ``impact_push_s`` times its highest speed beyond its own highest position so far (processed
  from the back; highway-env's impact is half the overlap predicted over one 0.1 s sub-step);
* speeds in ``[-reverse_speed_max, ...]`` for a vehicle with someone ahead in its band.

Every bound is an over-approximation under the assumptions (docs/assumptions.md).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from reach.occupancy import OtherVehicleBounds, other_vehicle_footprint_pad, other_vehicles_reach_bounds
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
    bnds: list[OtherVehicleBounds] = []
    for i, o in enumerate(world.others):
        blind = blind_lanes if (blind_mask is None or bool(blind_mask[i])) else frozenset()
        bands[i], changing[i] = spec.y_band(o, A, blind)
    x0 = np.array([o.x_m for o in world.others])
    lane_lo = np.array([bands[i][0] - world.others[i].width_m / 2 for i in range(n)])
    lane_hi = np.array([bands[i][1] + world.others[i].width_m / 2 for i in range(n)])
    overlap = (lane_lo[:, None] <= lane_hi[None, :]) & (lane_hi[:, None] >= lane_lo[None, :])
    has_ahead = np.zeros(n, dtype=bool)
    states = np.empty((n, 4))
    for i, o in enumerate(world.others):
        b = A.bounds_for(
            bands[i], changing[i], o.length_m, o.width_m, crashed=o.crashed, lane_width_m=spec.lane_width_m
        )
        heading = o.heading_rad if o.crashed else min(max(o.heading_rad, -b.heading_max_rad), b.heading_max_rad)
        states[i] = (o.x_m, o.y_m, heading, o.speed_mps)
        bnds.append(b)
    if n:
        c_lo[:], c_hi[:] = other_vehicles_reach_bounds(states, bnds, t, position_error_m=pe, speed_error_mps=se)
    # the chain, from the front: a vehicle's lowest x so far, less the chain gap, bounds every
    # vehicle behind it in an overlapping band (it runs into it, or backs away from it). The
    # ego (it never reverses: the monitor limits its braking to a stop) is ahead of those
    # behind it in any lane. Every vehicle ahead is final when one is reached, so its running
    # minimum (``low``) is taken once.
    ego_low = np.full(T, float(world_set.ego_set.lower[0]) - A.chain_gap_max_m)
    lengths = np.array([o.length_m for o in world.others])
    crashed = np.array([o.crashed for o in world.others], dtype=bool)
    low = np.empty((n, T))
    for i in sorted(range(n), key=lambda k: -x0[k]):
        ahead = (x0 > x0[i]) & overlap[i]
        ahead[i] = False
        if crashed[i]:
            # a crashed vehicle does not drive (a = -v): it moves back only when a vehicle ahead
            # comes back into it (a reversing leader), pushed by one impact beyond touching
            if ahead.any():
                touch = 0.5 * (lengths[i] + lengths[ahead].max())
                c_lo[i, :, 0] = np.minimum(c_lo[i, :, 0], low[ahead].min(axis=0) - touch
                                           - A.impact_push_s * A.reverse_speed_max_mps)
        else:
            alt = low[ahead].min(axis=0) - A.chain_gap_max_m if ahead.any() else None
            if world.ego.x_m > x0[i]:
                alt = ego_low if alt is None else np.minimum(alt, ego_low)
            if alt is not None:
                c_lo[i, :, 0] = np.minimum(c_lo[i, :, 0], alt)
                has_ahead[i] = True
        low[i] = np.minimum.accumulate(c_lo[i, :, 0])
    speeds = np.array([o.speed_mps for o in world.others])
    v0_lo, v0_hi = (speeds - se)[:, None], (speeds + se)[:, None]
    v_lo[:] = np.maximum(v0_lo + A.accel_min_mps2 * t, np.minimum(A.speed_min_mps, np.maximum(v0_lo, 0.0)))
    # a vehicle with someone ahead in its band may run into or back away from it
    v_lo[has_ahead] = np.minimum(v_lo[has_ahead], -A.reverse_speed_max_mps)
    v_hi[:] = np.maximum(np.minimum(np.maximum(A.speed_max_mps, v0_hi), v0_hi + A.accel_max_mps2 * t), v_lo)
    v_lo[crashed] = np.minimum(v0_lo[crashed], 0.0)
    v_hi[crashed] = np.maximum(v0_hi[crashed], 0.0)
    # and from the back: a vehicle that runs into the one ahead pushes it (highway-env's impact)
    # at most to touching plus the impact push beyond its own highest x so far; the impact is
    # half the overlap predicted over one sub-step: at most half the pusher's speed times the
    # sub-step (impact_push_s), beyond touching
    v_push = np.maximum.accumulate(np.maximum(v_hi, 0.0), axis=1)
    high = np.empty((n, T))
    for i in sorted(range(n), key=lambda k: x0[k]):
        behind = (x0 < x0[i]) & overlap[i]
        behind[i] = False
        if behind.any():
            gap = 0.5 * (lengths[i] + lengths[behind].max())
            push = high[behind].max(axis=0) + gap + A.impact_push_s * v_push[behind].max(axis=0)
            c_hi[i, :, 0] = np.maximum(c_hi[i, :, 0], push)
        high[i] = np.maximum.accumulate(c_hi[i, :, 0])
    pad = np.array([other_vehicle_footprint_pad(bnds[i], o.heading_rad) for i, o in enumerate(world.others)])
    pad = pad.reshape(n, 1, 2)
    o_lo[:] = c_lo - pad
    o_hi[:] = c_hi + pad
    return OthersPrediction(times_s=t, centre_lo=c_lo, centre_hi=c_hi, occ_lo=o_lo, occ_hi=o_hi, speed_lo=v_lo,
                            speed_hi=v_hi, bands=tuple(bands), changing=tuple(changing),
                            bounds=tuple(bnds))
