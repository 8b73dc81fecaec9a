"""The incremental 2-D LP against cvxpy + Clarabel on hypothesis-generated half-plane sets."""

from __future__ import annotations

import math

import cvxpy as cp
import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from rta.controllers import lp2d
from rta.controllers.lp2d import Line

CLARABEL = dict(
    solver=cp.CLARABEL, tol_gap_abs=1e-12, tol_gap_rel=1e-12, tol_feas=1e-12, tol_ktratio=1e-10, max_iter=500
)
R = 10.0


@st.composite
def line_sets(draw: st.DrawFn) -> list[Line]:
    """Random lines, with parallel, anti-parallel and near-parallel copies mixed in."""
    n = draw(st.integers(1, 7))
    lines: list[Line] = []
    for _ in range(n):
        kind = draw(st.sampled_from(["random", "parallel", "antiparallel", "near"])) if lines else "random"
        p = np.array([draw(st.floats(-6, 6)), draw(st.floats(-6, 6))])
        if kind == "random":
            ang = draw(st.floats(0, 2 * math.pi))
        else:
            base = lines[draw(st.integers(0, len(lines) - 1))]
            ang = math.atan2(base.direction[1], base.direction[0])
            ang += {"parallel": 0.0, "antiparallel": math.pi, "near": draw(st.floats(-1e-6, 1e-6))}[kind]
        lines.append(Line(p, [math.cos(ang), math.sin(ang)]))
    return lines


def cvx_nearest(lines: list[Line], v_opt: np.ndarray) -> tuple[np.ndarray | None, bool]:
    """Clarabel's optimum (None if infeasible) and whether it reports full accuracy."""
    v = cp.Variable(2)
    cons = [cp.norm(v) <= R] + [
        ln.direction[0] * (v[1] - ln.point[1]) - ln.direction[1] * (v[0] - ln.point[0]) >= 0 for ln in lines
    ]
    prob = cp.Problem(cp.Minimize(cp.sum_squares(v - v_opt)), cons)
    prob.solve(**CLARABEL)
    if prob.status in ("infeasible", "infeasible_inaccurate"):
        return None, prob.status == "infeasible"
    return np.asarray(v.value), prob.status == "optimal"


def cvx_minimax(lines: list[Line]) -> float:
    v, t = cp.Variable(2), cp.Variable()
    cons = [cp.norm(v) <= R] + [
        ln.direction[0] * (ln.point[1] - v[1]) - ln.direction[1] * (ln.point[0] - v[0]) <= t for ln in lines
    ]
    prob = cp.Problem(cp.Minimize(t), cons)
    prob.solve(**CLARABEL)
    return float(prob.value)


def min_violation_margin(lines: list[Line]) -> float:
    """How robustly (in)feasible the set is: the minimax violation's distance from 0."""
    return abs(cvx_minimax(lines))


@given(line_sets(), st.floats(-12, 12), st.floats(-12, 12))
def test_nearest_velocity_matches_clarabel(lines: list[Line], vx: float, vy: float) -> None:
    v_opt = np.array([vx, vy])
    res = lp2d.solve(lines, R, v_opt)
    ref, accurate = cvx_nearest(lines, v_opt)
    margin = min_violation_margin(lines)
    if margin < 1e-6:
        return  # on the feasibility boundary: either answer is right to solver precision
    assert res.feasible == (ref is not None)
    if ref is not None:
        assert all(ln.violation(res.velocity) <= 1e-9 for ln in lines)
        assert np.hypot(*res.velocity) <= R + 1e-9
        if accurate:
            assert np.linalg.norm(res.velocity - ref) <= 1e-6
        else:  # the solver flags its answer inaccurate: ours must be at least as good
            assert np.sum((res.velocity - v_opt) ** 2) <= np.sum((ref - v_opt) ** 2) + 1e-7


@given(line_sets())
def test_least_violation_matches_clarabel(lines: list[Line]) -> None:
    if lp2d.solve(lines, R, np.zeros(2)).feasible:
        return
    v, worst = lp2d.least_violation(lines, R)
    ref = cvx_minimax(lines)
    if abs(ref) < 1e-5:  # degenerate (measure-zero) feasible set: rounding decides
        assert worst <= 1e-5
    else:
        assert worst == pytest.approx(ref, abs=1e-6)
    assert np.hypot(*v) <= R + 1e-9


def test_parallel_opposite_lines_infeasible() -> None:
    a = Line([0.0, 1.0], [1.0, 0.0])  # permitted y >= 1
    b = Line([0.0, -1.0], [-1.0, 0.0])  # permitted y <= -1
    assert not lp2d.solve([a, b], R, np.zeros(2)).feasible
    v, worst = lp2d.least_violation([a, b], R)
    assert worst == pytest.approx(1.0, abs=1e-9) and v[1] == pytest.approx(0.0, abs=1e-9)


def test_from_halfplane() -> None:
    ln = Line.from_halfplane([1.0, 0.0], 3.0)  # x <= 3
    assert ln.violation(np.array([2.0, 5.0])) < 0 < ln.violation(np.array([4.0, 0.0]))


def test_fallback_is_the_argmax_of_the_papers_score() -> None:
    """Alg. 1 lines 13-18 recomputed independently on an infeasible decision."""
    from rta.controllers import OrcaDrive
    from rta.world import VehicleState, WorldState

    ctl = OrcaDrive()
    ego = VehicleState(0.0, 8.0, 0.0, 20.0)
    others = (VehicleState(9.0, 8.0, 0.0, 0.0), VehicleState(0.0, 4.0, 0.0, 20.0), VehicleState(-9.0, 8.0, 0.0, 25.0))
    w = WorldState(ego, others)
    dec = ctl.decide(w)
    assert dec.used_fallback
    own, _ = ctl._own_lines(w)
    c = ctl.config
    v_lo, v_hi = ctl._speed_range(ego.speed_mps)
    h_lo, h_hi = ctl._heading_range(ego.heading_rad, ego.speed_mps)
    best, best_score = None, -math.inf
    for sp in np.linspace(v_lo, v_hi, c.fallback_samples):
        for h in np.linspace(h_lo, h_hi, c.fallback_samples):
            v = sp * np.array([math.cos(h), math.sin(h)])
            road_bad = sum(max(ln.violation(v), 0.0) for ln in own[-2:])
            road_bad += sum(max(float(np.hypot(*v)) + ln.violation(np.zeros(2)), 0.0) for ln in dec.stop_lines)
            score = (
                c.w_orca * sum(min(-ln.violation(v), 1.0) for ln in dec.orca_lines)
                - c.w_current * float(np.hypot(*(v - ego.velocity)))
                - 1e6 * road_bad
            )
            if score > best_score + 1e-12:
                best, best_score = v, score
    assert np.allclose(dec.velocity, best, atol=1e-9)
