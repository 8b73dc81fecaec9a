"""Algebraic laws of the set operations, checked by hypothesis."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from reach import Interval, Zonotope

from .strategies import directions, intervals, zonotopes

TOL = 1e-7


@given(zonotopes(dim=3), st.data())
def test_support_of_linear_map_is_support_in_mapped_direction(Z: Zonotope, data: st.DataObject) -> None:
    M = np.array(data.draw(st.lists(st.floats(-3, 3), min_size=6, max_size=6))).reshape(2, 3)
    d = data.draw(directions(2))
    assert Z.linear_map(M).support(d) == pytest.approx(Z.support(M.T @ d), abs=TOL, rel=1e-9)


@given(zonotopes(dim=3), zonotopes(dim=3), directions(3))
def test_minkowski_sum_adds_support_functions(Z1: Zonotope, Z2: Zonotope, d: np.ndarray) -> None:
    assert Z1.minkowski_sum(Z2).support(d) == pytest.approx(Z1.support(d) + Z2.support(d), abs=TOL, rel=1e-9)


@given(zonotopes(dim=3), directions(3))
def test_interval_hull_contains_set(Z: Zonotope, d: np.ndarray) -> None:
    H = Z.interval_hull()
    assert isinstance(H, Interval)
    assert H.support(d) >= Z.support(d) - TOL
    assert np.allclose(H.lower, Z.center - np.abs(Z.generators).sum(axis=1))


@given(zonotopes(dim=3, max_generators=12), st.sampled_from(["girard", "pca"]), st.floats(1.0, 3.0), directions(3))
def test_reduce_contains_set(Z: Zonotope, method: str, order: float, d: np.ndarray) -> None:
    R = Z.reduce(order, method)
    assert R.num_generators <= int(order * 3) or R.num_generators <= Z.num_generators
    assert R.support(d) >= Z.support(d) - TOL


@given(zonotopes(dim=3, max_generators=10))
def test_reduce_contains_every_factor_vertex(Z: Zonotope) -> None:
    R = Z.reduce(1.0)
    rng = np.random.default_rng(0)
    signs = rng.choice([-1.0, 1.0], size=(200, Z.num_generators))
    pts = Z.center + signs @ Z.generators.T if Z.num_generators else Z.center[None]
    assert all(R.contains_point(p, tol=1e-7) for p in pts[:40])


@given(zonotopes(dim=2, max_generators=5), zonotopes(dim=1, max_generators=3), directions(3))
def test_cartesian_product_support_separates(Z1: Zonotope, Z2: Zonotope, d: np.ndarray) -> None:
    P = Z1.cartesian_product(Z2)
    assert P.support(d) == pytest.approx(Z1.support(d[:2]) + Z2.support(d[2:]), abs=TOL, rel=1e-9)


@given(zonotopes(dim=4), directions(2))
def test_project_is_linear_map(Z: Zonotope, d: np.ndarray) -> None:
    M = np.zeros((2, 4))
    M[0, 3] = M[1, 1] = 1.0
    assert Z.project([3, 1]).support(d) == pytest.approx(Z.linear_map(M).support(d), abs=TOL)


@given(zonotopes(dim=3, max_generators=6), st.data())
def test_contains_points_agrees_with_lp(Z: Zonotope, data: st.DataObject) -> None:
    rng = np.random.default_rng(data.draw(st.integers(0, 1000)))
    p = Z.num_generators
    a = rng.uniform(-1.3, 1.3, size=(30, p)) if p else np.zeros((30, 0))
    pts = Z.center + a @ Z.generators.T
    fast = Z.contains_points(pts)
    slow = np.array([Z.contains_point(q) for q in pts])
    # points well inside (all |a| <= 1) are members by construction
    assert np.all(fast[np.all(np.abs(a) <= 1.0, axis=1)])
    assert np.array_equal(fast, slow)


def test_contains_point_exact_on_a_thin_diagonal_zonotope() -> None:
    Z = Zonotope([0.0, 0.0], [[1.0, 0.0], [1.0, 0.01]])
    assert Z.contains_point([0.9, 0.9])
    assert not Z.contains_point([0.9, 0.8])  # inside the interval hull, outside Z
    assert Z.interval_hull().contains_point([0.9, 0.8])


@given(zonotopes(dim=2, max_generators=6), directions(2))
def test_polygon_has_the_support_function(Z: Zonotope, d: np.ndarray) -> None:
    V = Z.polygon_vertices()
    assert np.max(V @ d) == pytest.approx(Z.support(d), abs=1e-6, rel=1e-9)


@given(intervals(dim=3), directions(3))
def test_interval_is_a_zonotope(B: Interval, d: np.ndarray) -> None:
    Z = Zonotope(B.center, B.generators)
    assert B.support(d) == pytest.approx(Z.support(d), abs=TOL)
    assert np.allclose(B.generators, np.diag(B.radius))


def test_interval_operations_stay_intervals() -> None:
    A = Interval([0, 0], [1, 2])
    B = Interval([-1, 1], [0, 1])
    assert isinstance(A.minkowski_sum(B), Interval)
    assert isinstance(A.translate([1, 1]), Interval)
    assert isinstance(A.cartesian_product(B), Interval)
    assert isinstance(A.project([1]), Interval)
    assert not isinstance(A.linear_map([[1, 1], [0, 1]]), Interval)
    S = A.minkowski_sum(B)
    assert np.allclose(S.lower, [-1, 1]) and np.allclose(S.upper, [1, 3])


def test_arrays_are_read_only() -> None:
    Z = Zonotope([0.0, 1.0], [[1.0], [2.0]])
    with pytest.raises(ValueError):
        Z.center[0] = 5.0
    with pytest.raises(ValueError):
        Z.generators[0, 0] = 5.0
    B = Interval([0.0], [1.0])
    with pytest.raises(ValueError):
        B.lower[0] = -1.0


def test_to_polygon_area() -> None:
    Z = Zonotope([0, 0], [[1, 1], [0, 1]])
    assert Z.to_polygon().area == pytest.approx(4.0)
    assert Interval([0, 0], [2, 3]).to_polygon().area == pytest.approx(6.0)
