"""The point simulator reproduces highway-env's own Vehicle.step to within 1e-9."""

from __future__ import annotations

import math

import numpy as np
import pytest

from reach import BicycleParams, simulate_bicycle

from .oracle import run_highway_env


@pytest.mark.parametrize(
    "speed_range,speed0",
    [(None, 20.0), ((0.0, 20.0), 19.5), ((5.0, 25.0), 24.9), ((10.0, 30.0), 35.0)],
)
def test_matches_highway_env_over_200_periods(speed_range, speed0) -> None:
    params = BicycleParams.highway_env(speed_range=speed_range, steering_max_rad=math.pi / 6)
    rng = np.random.default_rng(42)
    U = np.column_stack([rng.uniform(-5, 5, 200), rng.uniform(-math.pi / 6, math.pi / 6, 200)])
    x0 = np.array([3.0, 4.0, 0.1, speed0])
    ours = simulate_bicycle(x0, U, params=params)
    theirs = run_highway_env(x0[None], U[None], 5, 0.1, params)[0]
    assert ours.shape == (1001, 4)
    assert np.max(np.abs(ours - theirs)) <= 1e-9


def test_saturation_is_sticky_within_a_period() -> None:
    """clip_actions overwrites the stored action: once clipped, the lower acceleration
    persists for the rest of the period even after the speed drops under the limit."""
    params = BicycleParams.highway_env(speed_range=(0.0, 20.0))
    traj = simulate_bicycle([0, 0, 0, 20.5], [[5.0, 0.0]], params=params)
    # step 1: a -> min(5, 20 - 20.5) = -0.5, speed 20.45; it stays -0.5 while above 20
    assert traj[1, 3] == pytest.approx(20.45)
    assert traj[2, 3] == pytest.approx(20.40)  # a fresh clip would give 20.405
    assert traj[5, 3] == pytest.approx(20.25)


def test_steering_saturated_before_tan() -> None:
    params = BicycleParams.table2()
    a = simulate_bicycle([0, 0, 0, 10], [[0.0, 1.5]], params=params)
    b = simulate_bicycle([0, 0, 0, 10], [[0.0, math.pi / 6]], params=params)
    assert np.array_equal(a, b)
