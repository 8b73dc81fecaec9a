"""The premise check's screen (:func:`_screen`): every premise's test at once over the
vehicles (numpy), so that :func:`rta.spec.premises.check` runs its per-vehicle check only on
the vehicles that may violate one."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from rta.spec.premise_scene import _expected_arrays, _scene
from rta.spec.premise_types import _TOL
from rta.world import WorldState

if TYPE_CHECKING:
    from rta.spec.premise_types import Expectation
    from rta.spec.safety import SafetySpec


# A bound on how far the screen's corners (a closed form) may lie from VehicleState.corners()
# (a product of matrices), relative to the magnitudes involved: rounding is some 1e-16 of them
_SCREEN_MARGIN = 1e-9


def _screen(expected: Expectation, world: WorldState, spec: SafetySpec, pairs: list[tuple[int, int]],
            j: int) -> list[bool]:
    """For each pair, whether :func:`~rta.spec.premises._check_vehicle` may report the vehicle:
    every premise's test at once over the vehicles (numpy), exact where it is the check's own
    arithmetic (the centre's x, the speed, the band, the cut-in lane's skip) and a superset where
    the check reads the footprint's corners (their extent in closed form, widened by a margin far
    above rounding). A vehicle not flagged has no violation; a flagged one is checked as before."""
    p = expected.prediction
    m = len(pairs)
    rows = np.fromiter((i for i, _ in pairs), dtype=np.intp, count=m)
    cols = np.fromiter((k for _, k in pairs), dtype=np.intp, count=m)
    scene = _scene(world, spec)
    arr = _expected_arrays(expected)
    x, y, h, v, ln, wd = scene.state()[rows].T
    clo, chi = p.centre_lo[cols, j], p.centre_hi[cols, j]
    flag = (x < clo[:, 0] - _TOL) | (x > chi[:, 0] + _TOL)  # "longitudinal"
    flag |= (v < p.speed_lo[cols, j] - _TOL) | (v > p.speed_hi[cols, j] + _TOL)  # "speed"
    # "footprint": any side over (the check takes the maximum of a subset of them)
    c, s = np.abs(np.cos(h)), np.abs(np.sin(h))
    ex, ey = ln / 2 * c + wd / 2 * s, ln / 2 * s + wd / 2 * c
    olo, ohi = p.occ_lo[cols, j], p.occ_hi[cols, j]
    margin = _SCREEN_MARGIN * (1.0 + np.abs(x) + np.abs(y) + ln + wd + np.abs(olo).sum(axis=1) + np.abs(ohi).sum(axis=1))
    lim = _TOL - margin
    with np.errstate(invalid="ignore", over="ignore"):
        flag |= ~((olo[:, 0] - (x - ex) <= lim) & ((x + ex) - ohi[:, 0] <= lim)
                  & (olo[:, 1] - (y - ey) <= lim) & ((y + ey) - ohi[:, 1] <= lim))
    # "band" (then the check goes on to the next vehicle)
    if float(p.times_s[j]) <= expected.period_s + 1e-6:
        # (each allowed interval's a - _TOL and b + _TOL, NaN past a vehicle's own: no test holds)
        yy = y[:, None]
        flag |= ~((arr["a_lo"][cols] <= yy) & (yy <= arr["b_hi"][cols])).any(axis=1)
    # "cut-in": a lane the ego occupied and is seen in, not in the vehicle's band and occupancy,
    # that its footprint may reach, with its front past the ego's rear
    lanes = sorted(expected.ego_lanes & scene.seen(expected.seen_m))
    if lanes:
        ego = world.ego
        band = arr["bands"][cols]
        w2 = spec.lane_width_m / 2
        past = ~(x + ln / 2 <= ego.x_m - ego.length_m / 2)
        for lane in lanes:
            lc = spec.lane_center(lane)
            skip = ((band[:, 0] - _TOL <= lc) & (lc <= band[:, 1] + _TOL)
                    & (olo[:, 1] - _TOL <= lc) & (lc <= ohi[:, 1] + _TOL))
            reach = ((y + ey) > lc - w2 + _TOL - margin) & ((y - ey) < lc + w2 - _TOL + margin)
            flag |= ~skip & reach & past
    return flag.tolist()
