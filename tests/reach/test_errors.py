"""Bad input raises the project's typed errors, naming the function, the expectation and the value."""

from __future__ import annotations

import math

import numpy as np
import pytest

import reach
from reach import (
    BicycleParams,
    Interval,
    InvalidInputError,
    NonFiniteError,
    ShapeError,
    SimplexDriveError,
    UnknownOptionError,
    Zonotope,
    reach_bicycle,
)

INIT = Interval.from_center_radius([0, 0, 0, 20.0], [0.5, 0.2, 0.02, 0.5])
U = Interval([-1.0, -0.1], [1.0, 0.1])


def test_hierarchy() -> None:
    for err in (InvalidInputError, ShapeError, NonFiniteError, UnknownOptionError, reach.SolverError):
        assert issubclass(err, SimplexDriveError)
    assert issubclass(ShapeError, ValueError)


def test_nan_center() -> None:
    with pytest.raises(NonFiniteError, match=r"Zonotope: expected center to be finite"):
        Zonotope([0.0, math.nan], np.eye(2))


def test_generator_shape_mismatch() -> None:
    with pytest.raises(ShapeError, match=r"Zonotope: expected generators with 2 rows, got shape \(3, 1\)"):
        Zonotope([0.0, 0.0], np.ones((3, 1)))


def test_negative_width() -> None:
    with pytest.raises(InvalidInputError, match=r"Interval: expected lower <= upper.*dims \[1\]"):
        Interval([0.0, 1.0], [1.0, 0.0])
    with pytest.raises(InvalidInputError, match=r"expected radius >= 0"):
        Interval.from_center_radius([0.0], [-1.0])


def test_unknown_integration() -> None:
    with pytest.raises(
        UnknownOptionError, match=r"reach_bicycle: expected integration to be one of 'euler', 'continuous', got 'rk4'"
    ):
        reach_bicycle(INIT, U, 1, integration="rk4")


def test_wrong_dimensions() -> None:
    with pytest.raises(ShapeError, match=r"reach_bicycle: expected a 4-D initial set, got dimension 3"):
        reach_bicycle(INIT.project([0, 1, 2]), U, 1)
    with pytest.raises(ShapeError, match=r"expected a 2-D input set, got dimension 4"):
        reach_bicycle(INIT, INIT, 1)
    with pytest.raises(InvalidInputError, match=r"expected initial to be a reach.Zonotope.*got ndarray"):
        reach_bicycle(np.zeros(4), U, 1)


def test_bad_counts() -> None:
    with pytest.raises(InvalidInputError, match=r"expected periods to be an integer >= 1, got 0"):
        reach_bicycle(INIT, U, 0)
    with pytest.raises(InvalidInputError, match=r"expected policy_period_s finite and > 0, got -0.5"):
        reach_bicycle(INIT, U, 1, policy_period_s=-0.5)
    with pytest.raises(InvalidInputError, match=r"expected 2 input sets \(one per period\), got 1"):
        reach_bicycle(INIT, [U], 2)


def test_bad_params() -> None:
    with pytest.raises(InvalidInputError, match=r"steering_max_rad < pi/2"):
        BicycleParams(steering_max_rad=2.0)
    with pytest.raises(InvalidInputError, match=r"unknown fields \['wheelbase'\]"):
        BicycleParams.highway_env(wheelbase=3.0)


def test_bad_reduce_and_dims() -> None:
    Z = Zonotope([0.0, 0.0], np.ones((2, 5)))
    with pytest.raises(UnknownOptionError, match=r"Zonotope.reduce: expected method"):
        Z.reduce(2, "nope")
    with pytest.raises(InvalidInputError, match=r"expected order >= 1"):
        Z.reduce(0.5)
    with pytest.raises(InvalidInputError, match=r"Zonotope.project: expected dims in range\(0, 2\)"):
        Z.project([0, 3])


def test_closed_loop_sharing_mismatch() -> None:
    def bad(S):
        return reach.CorrelatedInputSet(Zonotope([0.0, 0.0], np.zeros((2, 1))), shared=1)

    with pytest.raises(InvalidInputError, match=r"to share 4 generators"):
        reach_bicycle(INIT, bad, 1)
