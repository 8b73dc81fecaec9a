"""Occupancy sets contain sampled footprints; clearance agrees with shapely's distance."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from shapely.geometry import Polygon

from reach import (
    Interval,
    OtherVehicleBounds,
    Zonotope,
    clearance,
    ego_occupancy,
    ego_occupancy_hulls,
    other_vehicle_occupancy,
    reach_bicycle,
)
from reach.bicycle import BicycleParams

from .strategies import zonotopes


def corners(x: float, y: float, psi: float, L: float = 5.0, W: float = 2.0) -> np.ndarray:
    q = np.array([[L / 2, W / 2], [L / 2, -W / 2], [-L / 2, W / 2], [-L / 2, -W / 2]])
    R = np.array([[math.cos(psi), -math.sin(psi)], [math.sin(psi), math.cos(psi)]])
    return np.array([x, y]) + q @ R.T


@given(st.floats(-0.3, 0.3), st.floats(0.0, 0.4), st.integers(0, 10_000))
def test_ego_occupancy_contains_footprint_corners(psi0: float, r_psi: float, seed: int) -> None:
    S = Interval.from_center_radius([10.0, 2.0, psi0, 20.0], [0.5, 0.3, r_psi, 1.0])
    occ = ego_occupancy(S)
    rng = np.random.default_rng(seed)
    pts = []
    for _ in range(200):
        s = rng.uniform(S.lower, S.upper)
        s[2] = rng.choice([S.lower[2], S.upper[2], s[2]])
        pts.append(corners(s[0], s[1], s[2]))
    assert occ.contains_points(np.vstack(pts)).all()


@given(st.lists(zonotopes(dim=4), min_size=1, max_size=5), st.floats(3.0, 6.0), st.floats(1.5, 2.5))
def test_occupancy_hulls_are_the_hulls_of_the_occupancies(sets: list[Zonotope], L: float, W: float) -> None:
    """The fast path the safety check uses gives the same boxes as building each occupancy."""
    lo, hi = ego_occupancy_hulls(sets, L, W)
    for j, S in enumerate(sets):
        h = ego_occupancy(S, L, W).interval_hull()
        np.testing.assert_allclose(lo[j], h.lower, rtol=0, atol=1e-9 * (1 + np.abs(h.lower).max()))
        np.testing.assert_allclose(hi[j], h.upper, rtol=0, atol=1e-9 * (1 + np.abs(h.upper).max()))


def test_ego_occupancy_of_flowpipe_contains_simulated_corners() -> None:
    from reach import simulate_bicycle

    init = Interval.from_center_radius([0, 0, 0, 20.0], [0.5, 0.2, 0.02, 0.5])
    u = Interval([-2.0, -0.1], [2.0, 0.1])
    fp = reach_bicycle(init, u, 2, params=BicycleParams.table2())
    occs = [ego_occupancy(S) for S in fp.step_sets]
    rng = np.random.default_rng(0)
    for _ in range(100):
        x0 = rng.choice([init.lower, init.upper], axis=0) if rng.random() < 0.5 else rng.uniform(init.lower, init.upper)
        x0 = np.where(rng.random(4) < 0.5, init.lower, init.upper) if rng.random() < 0.5 else x0
        U = np.column_stack([rng.choice([-2.0, 2.0], 2), rng.choice([-0.1, 0.1], 2)])
        traj = simulate_bicycle(x0, U, params=BicycleParams.table2())
        for j, s in enumerate(traj):
            assert occs[j].contains_points(corners(*s[:3])).all()


@given(st.floats(0.0, 30.0), st.floats(-0.2, 0.2), st.integers(0, 10_000))
def test_other_vehicle_occupancy_contains_bounded_trajectories(v0: float, psi0: float, seed: int) -> None:
    b = OtherVehicleBounds(accel_min_mps2=-6, accel_max_mps2=3, speed_min_mps=0, speed_max_mps=35,
                           heading_max_rad=0.2, lateral_speed_max_mps=2.0)
    times = np.linspace(0, 2.0, 21)
    occ = other_vehicle_occupancy([5.0, 4.0, psi0, v0], b, times)
    occ_int = other_vehicle_occupancy([5.0, 4.0, psi0, v0], b, times, over_intervals=True)
    rng = np.random.default_rng(seed)
    dt = 0.01
    for _ in range(30):
        x, y, psi, v = 5.0, 4.0, psi0, v0
        pts_t = [corners(x, y, psi)]
        inner = []
        a = rng.choice([-6.0, 3.0, rng.uniform(-6, 3)])
        for k in range(200):
            if k % 20 == 0:
                a = rng.choice([-6.0, 3.0, rng.uniform(-6, 3)])
            psi_target = rng.choice([-0.2, 0.2])
            vy_cap = 2.0
            # heading bounded, lateral speed bounded
            psi = float(np.clip(psi + 0.05 * np.sign(psi_target - psi), -0.2, 0.2))
            if abs(v * math.sin(psi)) > vy_cap and v > 0:
                psi = math.copysign(math.asin(vy_cap / v), psi)
            x += v * math.cos(psi) * dt
            y += v * math.sin(psi) * dt
            v = float(np.clip(v + a * dt, 0.0, max(35.0, v0)))
            if (k + 1) % 10 == 0:
                pts_t.append(corners(x, y, psi))
            else:
                inner.append(((k + 1) // 10, corners(x, y, psi)))
        for j, c in enumerate(pts_t):
            assert occ[j].contains_points(c, tol=1e-6).all()
        for j, c in inner:
            assert occ_int[j].contains_points(c, tol=1e-6).all()


@given(zonotopes(dim=2, max_generators=4), zonotopes(dim=2, max_generators=4))
def test_clearance_is_a_lower_bound_and_decides_disjointness(Z1: Zonotope, Z2: Zonotope) -> None:
    res = clearance(Z1, Z2)
    P1, P2 = Z1.to_polygon(), Z2.to_polygon()
    d = P1.distance(P2)
    assert res.gap_lower_bound_m <= d + 1e-7
    if d > 1e-6:
        assert res.disjoint
    if P1.intersects(P2) and isinstance(P1, Polygon) and P1.intersection(P2).area > 1e-9:
        assert not res.disjoint


def test_clearance_exact_for_axis_aligned_boxes() -> None:
    res = clearance(Interval([0, 0], [1, 1]), Interval([3, 0], [4, 1]))
    assert res.disjoint and res.gap_lower_bound_m == pytest.approx(2.0)
    assert not clearance(Interval([0, 0], [1, 1]), Interval([0.5, 0.5], [2, 2])).disjoint


@given(st.lists(st.tuples(st.floats(-50, 50), st.floats(-1, 9), st.floats(-0.7, 0.7), st.floats(0, 30),
                          st.booleans(), st.booleans(), st.floats(0.0, 0.71)), min_size=1, max_size=6),
       st.floats(0.0, 0.5), st.floats(0.0, 1.0))
@settings(max_examples=30, deadline=None)
def test_batch_reach_bounds_equal_the_one_vehicle_bounds(vs, pe: float, se: float) -> None:
    """``other_vehicles_reach_bounds`` is ``other_vehicle_reach_bounds`` vectorised: the same boxes."""
    from reach.occupancy import other_vehicle_reach_bounds, other_vehicles_reach_bounds

    states, bounds = [], []
    for x, y, psi, v, crashed, banded, slip in vs:
        states.append([x, y, psi, v])
        bounds.append(OtherVehicleBounds(heading_max_rad=0.2 if banded else math.pi / 4, slip_max_rad=slip,
                                         crashed=crashed, lateral_offset_max_m=0.6 if banded else 4.6,
                                         y_min_m=y - 1 if banded else None, y_max_m=y + 1 if banded else None,
                                         impact_push_max_m=0.5))
    # a 3 s grid, and one that runs to the standing tail's 70 s (the batch sums each slip
    # integral only to its speed floor and extends it; the one-vehicle oracle sums it all)
    for times in (0.1 * np.arange(31), np.append(0.1 * np.arange(81), 70.0)):
        lo, hi = other_vehicles_reach_bounds(states, bounds, times, position_error_m=pe, speed_error_mps=se)
        for i, (s, b) in enumerate(zip(states, bounds, strict=True)):
            l1, h1 = other_vehicle_reach_bounds(s, b, times, position_error_m=pe, speed_error_mps=se)
            np.testing.assert_allclose(lo[i], l1, rtol=0, atol=1e-9)
            np.testing.assert_allclose(hi[i], h1, rtol=0, atol=1e-9)
