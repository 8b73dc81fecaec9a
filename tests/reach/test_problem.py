"""Reach as problem / algorithm / solution: solve() gives the same sets as the functions behind
it, both flowpipes answer the one protocol, and bad problems or methods are typed errors."""

from __future__ import annotations

import numpy as np
import pytest

from reach import (
    FlowpipeLike,
    Interval,
    InvalidInputError,
    ReachProblem,
    ShapeError,
    TaylorMethod,
    ZonotopeMethod,
    reach_bicycle,
    reach_bicycle_taylor,
)
from reach.solve import solve  # the function (``reach.solve`` is the package)

S0 = Interval([0.0, 4.0, -0.01, 14.9], [0.2, 4.1, 0.01, 15.1])
U = Interval([-1.0, -0.05], [1.0, 0.05])


def test_solve_is_the_function_behind_it_and_one_protocol() -> None:
    prob = ReachProblem(S0, U, 2)
    z = solve(prob)
    ref = reach_bicycle(S0, U, 2)
    assert all(np.allclose(a.center, b.center) and np.allclose(a.generators, b.generators)
               for a, b in zip(z.step_sets, ref.step_sets, strict=True))
    t = solve(prob, TaylorMethod(degree=2))
    ref_t = reach_bicycle_taylor(S0, U, 2, degree=2)
    assert len(t.step_sets) == len(ref_t.step_sets) == 11
    from shapely.geometry import Point

    from reach import simulate_bicycle

    d = np.array([1.0, 0.0, 0.0, 0.0])
    runs = [simulate_bicycle(s, np.array([u, u]), params=prob.params)
            for s in ([0.2, 4.1, 0.01, 15.1], [0.0, 4.0, -0.01, 14.9]) for u in ([1.0, 0.05], [-1.0, -0.05])]
    for fp in (z, t):  # Euler semantics: highway-env's own step must lie inside
        assert isinstance(fp, FlowpipeLike)
        assert fp.interval_support_upper(3, d) >= max(r[4][0] for r in runs) - 1e-9  # the state after 4 sub-steps
        poly = fp.interval_outer_polygon(3)
        assert all(poly.buffer(1e-9).contains(Point(r[4][0], r[4][1])) for r in runs)
        assert fp.dt_s == pytest.approx(0.1)
    cont = solve(prob, ZonotopeMethod(integration="continuous"))
    assert (
        isinstance(cont, FlowpipeLike) and cont.integration == "continuous" and cont.interval_outer_polygon(0).area > 0
    )


def test_bad_problems_and_methods_are_typed_errors() -> None:
    with pytest.raises(InvalidInputError, match="initial"):
        ReachProblem("box", U, 2)  # type: ignore[arg-type]
    with pytest.raises(ShapeError, match="4-D"):
        ReachProblem(Interval([0.0], [1.0]), U, 2)
    with pytest.raises(InvalidInputError, match="periods"):
        ReachProblem(S0, U, 0)
    with pytest.raises(Exception, match="integration"):
        ZonotopeMethod(integration="rk4")
    with pytest.raises(InvalidInputError, match="degree"):
        TaylorMethod(degree=9)
    with pytest.raises(InvalidInputError, match="ReachProblem"):
        solve("problem")  # type: ignore[arg-type]
