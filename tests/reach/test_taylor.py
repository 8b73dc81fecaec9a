"""Taylor models and ``reach_bicycle_taylor``: arithmetic inclusion, soundness against
highway-env's own ``Vehicle``, the support bound, a canary, bad input."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
from hypothesis import event, given
from hypothesis import strategies as st

import reach.sets.taylor as tm
from reach import (
    BicycleParams,
    Interval,
    SetTooLargeError,
    ShapeError,
    TaylorModel,
    TaylorModelSet,
    reach_bicycle_taylor,
)
from reach.errors import InvalidInputError, SimplexDriveError
from reach.sets.taylor import basis

from .oracle import run_highway_env, sample_cases
from .strategies import reach_cases

PARAMS = BicycleParams.table2()
N_TRAJ = 1000

coef = st.floats(-2.0, 2.0, allow_nan=False)


def _affine(b: tm.PolyBasis, c0: float, grad: list[float]) -> TaylorModel:
    return TaylorModel.affine(b, c0, np.array(grad))


def _points(m: int, n: int = 400, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    verts = np.array(list(itertools.product((-1.0, 1.0), repeat=m)))
    return np.vstack([verts, rng.uniform(-1, 1, size=(n, m))])


def _included(T: TaylorModel, P: np.ndarray, truth: np.ndarray) -> bool:
    err = truth - T.basis.monomials_at(P) @ T.coeffs
    return bool(np.all(err >= T.lo - 1e-12) and np.all(err <= T.hi + 1e-12))


@given(st.integers(1, 4), coef, st.lists(coef, min_size=3, max_size=3), coef, st.lists(coef, min_size=3, max_size=3))
def test_arithmetic_encloses_the_functions(degree: int, c1: float, g1: list[float], c2: float, g2: list[float]) -> None:
    b = basis(3, degree)
    a, c = _affine(b, c1, g1), _affine(b, c2, g2)
    P = _points(3)
    fa, fc = c1 + P @ np.array(g1), c2 + P @ np.array(g2)
    assert _included(a * c, P, fa * fc)
    assert _included(a.sin(), P, np.sin(fa))
    assert _included(a.cos(), P, np.cos(fa))
    assert _included((a * c).cos() * a + c.scale(-0.5), P, np.cos(fa * fc) * fa - 0.5 * fc)
    assert _included((a.sin() * c.cos()).sin(), P, np.sin(np.sin(fa) * np.cos(fc)))
    lo, hi = (a * c).bound()
    assert np.all(fa * fc >= lo - 1e-12) and np.all(fa * fc <= hi + 1e-12)


def _factor_samples(m: int, n0: int, periods: int, n: int, seed: int = 0) -> np.ndarray:
    """Vertices of the initial factors with every constant bang-bang input, then random
    vertices and uniform points of the factor box."""
    rng = np.random.default_rng(seed)
    rows = []
    for v in itertools.product((-1.0, 1.0), repeat=n0):
        for a, s in itertools.product((-1.0, 1.0), repeat=2):
            rows.append(list(v) + [a, s] * periods)
    F = np.array(rows).reshape(-1, m)
    k = n - len(F)
    return np.vstack([F, rng.choice([-1.0, 1.0], size=(k // 2, m)), rng.uniform(-1, 1, size=(k - k // 2, m))])


def _speed_box_leaves_range(case: dict) -> bool:
    init, u, periods = case["initial"], case["inputs"], case["periods"]
    lo, hi = init.interval_hull().lower[3], init.interval_hull().upper[3]
    T = 0.5 * periods
    return lo + min(0.0, u.lower[0]) * T < PARAMS.min_speed_mps or hi + max(0.0, u.upper[0]) * T > PARAMS.max_speed_mps


@given(reach_cases())
def test_taylor_sets_contain_highway_env_trajectories(case: dict) -> None:
    try:
        fp = reach_bicycle_taylor(case["initial"], case["inputs"], case["periods"], params=PARAMS)
    except SetTooLargeError:
        assert _speed_box_leaves_range(case)
        event("refused: the speed set reaches a limit")
        return
    event("propagated")
    n0 = fp.factors - 2 * case["periods"]
    F = _factor_samples(fp.factors, n0, case["periods"], N_TRAJ)
    X0, U = fp.realize(F)
    traj = run_highway_env(X0, U, fp.substeps, fp.dt_s, PARAMS)
    for j, S in enumerate(fp.step_sets):
        inside = S.encloses(F, traj[:, j])
        assert inside.all(), f"sub-step {j}: {int((~inside).sum())} of {len(F)} runs escape"
    # the support bound and the outer polygon, against states sampled without the factors
    X0s, Us = sample_cases(case["initial"], case["inputs"], case["periods"], 300)
    final = np.vstack([run_highway_env(X0s, Us, fp.substeps, fp.dt_s, PARAMS)[:, -1], traj[:, -1]])
    rng = np.random.default_rng(1)
    for d in rng.normal(size=(3, 4)):
        assert fp.final_set.support_upper(d, max_boxes=50).upper >= float(np.max(final @ d)) - 1e-9
    poly = fp.final_set.outer_polygon((0, 1), directions=12, max_boxes=30)
    from shapely.geometry import MultiPoint

    assert poly.buffer(1e-7).contains(MultiPoint([tuple(p) for p in final[:, :2]]))
    # the motion between two sub-steps: points on each run's segment
    j = len(fp.step_sets) // 2 - 1
    seg = np.vstack([traj[:, j] + f * (traj[:, j + 1] - traj[:, j]) for f in (0.25, 0.5, 0.75)])
    d = rng.normal(size=4)
    assert fp.interval_support_upper(j, d, max_boxes=50) >= float(np.max(seg @ d)) - 1e-9
    ipoly = fp.interval_outer_polygon(j, directions=8, max_boxes=20)
    assert ipoly.buffer(1e-7).contains(MultiPoint([tuple(p) for p in seg[:, :2]]))


def test_canary_without_series_remainder_is_caught(monkeypatch: pytest.MonkeyPatch) -> None:
    """The same check must fail when the Lagrange remainder of sin / cos is dropped."""
    monkeypatch.setattr(tm, "_SERIES_REMAINDER_SCALE", 0.0)
    init = Interval.from_center_radius([0, 0, 0, 20.0], [0.5, 0.2, 0.02, 0.5])
    u = Interval([-2.0, -0.05], [2.0, 0.05])
    fp = reach_bicycle_taylor(init, u, 4, params=PARAMS)
    F = _factor_samples(fp.factors, 4, 4, N_TRAJ)
    X0, U = fp.realize(F)
    traj = run_highway_env(X0, U, fp.substeps, fp.dt_s, PARAMS)
    escapes = sum(int((~S.encloses(F, traj[:, j])).sum()) for j, S in enumerate(fp.step_sets))
    assert escapes > 0


def test_tighter_than_the_zonotope_where_the_heading_spreads() -> None:
    """Case B8 of the benchmark (4 s, steering +-0.05 rad): the Taylor-model set's (x, y)
    outer polygon is smaller than the zonotope's projection and still holds every vertex run."""
    from reach import reach_bicycle

    init = Interval.from_center_radius([0, 0, 0, 20.0], [0.5, 0.2, 0.02, 0.5])
    u = Interval([-2.0, -0.05], [2.0, 0.05])
    fp = reach_bicycle_taylor(init, u, 8, params=PARAMS)
    poly = fp.final_set.outer_polygon((0, 1), directions=24, max_boxes=60)
    zono = reach_bicycle(init, u, 8, params=PARAMS).final_set.to_polygon((0, 1))
    assert poly.area < 0.6 * zono.area
    F = _factor_samples(fp.factors, 4, 8, 300)
    X0, U = fp.realize(F)
    final = run_highway_env(X0, U, fp.substeps, fp.dt_s, PARAMS)[:, -1]
    from shapely.geometry import MultiPoint

    assert poly.buffer(1e-7).contains(MultiPoint([tuple(p) for p in final[:, :2]]))


def test_support_upper_bounds_a_polynomial_and_is_nearly_attained() -> None:
    rng = np.random.default_rng(3)
    b = basis(4, 3)
    models = [TaylorModel(b, rng.normal(size=b.size) / np.maximum(1, b.deg) ** 2, -0.01, 0.02) for _ in range(2)]
    S = TaylorModelSet(models)
    P = _points(4, 5000)
    vals = S.evaluate(P)
    for d in rng.normal(size=(8, 2)):
        sb = S.support_upper(d, tol=1e-4, max_boxes=2000)
        best = float(np.max(vals @ d))
        rem = float(np.sum(np.where(d >= 0, d * 0.02, d * -0.01)))
        assert sb.upper >= best + rem - 1e-9
        # the point found is real, at least as good as the samples, and the gap is closed
        assert sb.lower == pytest.approx(float(S.evaluate(sb.point[None])[0] @ d) + rem, abs=1e-9)
        assert np.all(np.abs(sb.point) <= 1.0)
        assert sb.lower >= best + rem - 1e-9
        assert sb.upper - sb.lower <= 1e-4 * (2 * np.abs(d) @ np.abs(S._coeffs).sum(axis=1)) + 1e-6
    Z = S.to_zonotope()
    assert np.all(Z.contains_points(vals + np.array([0.005, 0.005]), tol=1e-9))


def test_speed_limit_is_refused_with_a_typed_error() -> None:
    init = Interval.from_center_radius([0, 0, 0, 39.0], [0.5, 0.2, 0.02, 0.5])
    with pytest.raises(SetTooLargeError, match="speed set"):
        reach_bicycle_taylor(init, Interval([1.0, 0.0], [2.0, 0.0]), 2, params=PARAMS)


def test_bad_input_raises_typed_errors() -> None:
    init = Interval.from_center_radius([0, 0, 0, 20.0], [0.5, 0.2, 0.02, 0.5])
    u = Interval([-1.0, -0.01], [1.0, 0.01])
    with pytest.raises(ShapeError, match="4-D initial set"):
        reach_bicycle_taylor(Interval([0, 0], [1, 1]), u, 1)
    with pytest.raises(InvalidInputError, match="expected initial a Zonotope"):
        reach_bicycle_taylor(np.zeros(4), u, 1)  # type: ignore[arg-type]
    with pytest.raises(ShapeError, match="expected 3 input sets"):
        reach_bicycle_taylor(init, [u, u], 3)
    with pytest.raises(InvalidInputError, match="reach_bicycle_taylor: expected degree"):
        reach_bicycle_taylor(init, u, 1, degree=0)
    with pytest.raises(InvalidInputError, match="periods"):
        reach_bicycle_taylor(init, u, 0)
    with pytest.raises(InvalidInputError, match="an Interval"):
        reach_bicycle_taylor(init, "box", 1)  # type: ignore[arg-type]
    fp = reach_bicycle_taylor(init, u, 1)
    with pytest.raises(ShapeError, match="direction of shape"):
        fp.final_set.support_upper([1.0, 0.0])
    with pytest.raises(InvalidInputError, match="distinct dims"):
        fp.final_set.outer_polygon((0, 0))
    with pytest.raises(InvalidInputError, match="expected j in"):
        fp.interval_support_upper(5, [1, 0, 0, 0])
    with pytest.raises(ShapeError, match="factors of shape"):
        fp.realize(np.zeros((2, 3)))
    assert issubclass(SetTooLargeError, SimplexDriveError)
    assert math.isfinite(fp.final_set.support_upper([1, 0, 0, 0]).upper)


@given(st.lists(st.tuples(st.floats(-1.0, 1.0), st.floats(0.0, 2.0)), min_size=3, max_size=3))
def test_monomial_ranges_and_values(box: list[tuple[float, float]]) -> None:
    """Every monomial's value at points of a sub-box (its corners included) lies in its range."""
    b = basis(3, 4)
    lo = np.array([c for c, _ in box])
    hi = np.minimum(lo + np.array([w for _, w in box]), 1.0)
    rng = np.random.default_rng(0)
    corners = np.array(list(itertools.product(*zip(lo, hi, strict=True))))
    P = np.vstack([corners, lo + (hi - lo) * rng.uniform(size=(200, 3)), np.clip(np.zeros((1, 3)), lo, hi)])
    V = b.monomials_at(P)
    direct = np.prod(P[:, None, :] ** b.exps[None], axis=2)
    assert np.allclose(V, direct, rtol=1e-12, atol=1e-14)
    mlo, mhi = b.monomial_ranges(lo, hi)
    assert np.all(V >= mlo - 1e-12) and np.all(V <= mhi + 1e-12)


def test_one_input_box_per_period_and_a_point_input() -> None:
    """A sequence of boxes (one per period, one of them a point) against highway-env runs."""
    init = Interval.from_center_radius([5.0, 4.0, 0.05, 12.0], [0.3, 0.1, 0.01, 0.4])
    seq = [Interval([-3.0, 0.1], [-1.0, 0.2]), Interval([0.5, -0.05], [0.5, -0.05]), Interval([1.0, -0.3], [2.0, 0.0])]
    fp = reach_bicycle_taylor(init, seq, 3, params=PARAMS)
    F = _factor_samples(fp.factors, 4, 3, 400)
    X0, U = fp.realize(F)
    assert np.allclose(U[:, 1, :], [0.5, -0.05])
    assert np.all((U[:, 0, 0] >= -3.0) & (U[:, 0, 0] <= -1.0) & (U[:, 2, 1] >= -0.3 - 1e-12) & (U[:, 2, 1] <= 1e-12))
    traj = run_highway_env(X0, U, fp.substeps, fp.dt_s, PARAMS)
    for j, S in enumerate(fp.step_sets):
        assert S.encloses(F, traj[:, j]).all(), j


@pytest.mark.parametrize("max_boxes", [1, 3, 20])
def test_support_upper_is_sound_when_stopped_early(max_boxes: int) -> None:
    """Stopped after a few sub-boxes the bound must still hold: polynomials with strong cubic
    terms (the second-order form alone would under-estimate them) and a convex bowl (its
    maximum at a corner, where the concave-quadratic bound needs its shift), on a dense grid."""
    b = basis(2, 3)
    grid = np.stack(np.meshgrid(np.linspace(-1, 1, 81), np.linspace(-1, 1, 81)), axis=-1).reshape(-1, 2)
    V = b.monomials_at(grid)
    rng = np.random.default_rng(7)
    cubic = b.deg == 3
    special = np.zeros(b.size)
    special[b.index_of((3, 0))] = 1.0
    special[b.index_of((1, 0))] = -0.1  # x^3 - 0.1 x: flat at the centre, 0.9 at x = 1
    bowl = np.zeros(b.size)
    bowl[b.index_of((2, 0))], bowl[b.index_of((0, 2))], bowl[b.index_of((0, 1))] = 1.0, 0.5, -0.1
    bowl[b.index_of((1, 1))] = 0.3  # convex: max 1.9 at (-1, -1), not the corner the centre's gradient points to
    polys = [special, bowl] + [rng.normal(size=b.size) * np.where(cubic, 3.0, 0.3) for _ in range(6)]
    for c in polys:
        S = TaylorModelSet([TaylorModel(b, c)])
        for d in (1.0, -1.0):
            sb = S.support_upper([d], max_boxes=max_boxes)
            assert sb.upper >= float(np.max(d * (V @ c))) - 1e-9


def test_support_upper_of_convex_quadratics_after_one_box() -> None:
    """A convex quadratic's maximum is at a vertex of the box (enumerated exactly); the bound
    after a single sub-box must reach it (the concave-quadratic bound needs its shift here)."""
    b = basis(4, 2)
    V = np.array(list(itertools.product((-1.0, 1.0), repeat=4)))
    M = b.monomials_at(V)
    rng = np.random.default_rng(0)
    for _ in range(40):
        A = rng.normal(size=(4, 4))
        H = A @ A.T * 0.5
        c = np.zeros(b.size)
        for i in range(4):
            c[b.index_of(tuple(int(k == i) for k in range(4)))] = 0.05 * rng.normal()
            for j in range(i, 4):
                e = [0] * 4
                e[i] += 1
                e[j] += 1
                c[b.index_of(tuple(e))] = H[i, j] / 2 if i == j else H[i, j]
        sb = TaylorModelSet([TaylorModel(b, c)]).support_upper([1.0], max_boxes=1)
        assert sb.upper >= float(np.max(M @ c)) - 1e-9
