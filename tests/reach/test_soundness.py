"""Soundness of reach_bicycle against independent simulators (zero escapes, exact membership).

Each hypothesis case runs at least 1000 trajectories, including every vertex of the initial
set with every constant bang-bang input, through highway-env's own ``Vehicle`` (euler) or
``solve_ivp`` at rtol 1e-10 (continuous). A canary shows that the same check catches a
variant without the Lagrange remainder.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import reach.solve.bicycle_reach as br
import reach.solve.substep as substep
from reach import BicycleParams, Interval, Zonotope, reach_bicycle

from .oracle import count_escapes, sample_cases
from .strategies import reach_cases

N_TRAJ = 1000
PARAMS = BicycleParams.table2()


@given(reach_cases())
def test_euler_sets_contain_highway_env_trajectories(case: dict) -> None:
    fp = reach_bicycle(case["initial"], case["inputs"], case["periods"], params=PARAMS)
    X0, U = sample_cases(case["initial"], case["inputs"], case["periods"], N_TRAJ)
    esc = count_escapes(fp, X0, U)
    assert esc["step"] == 0, esc
    assert esc["interval"] == 0, esc


@settings(max_examples=4)
@given(reach_cases())
def test_continuous_sets_contain_ode_solutions(case: dict) -> None:
    fp = reach_bicycle(case["initial"], case["inputs"], case["periods"], params=PARAMS, integration="continuous")
    X0, U = sample_cases(case["initial"], case["inputs"], case["periods"], N_TRAJ)
    esc = count_escapes(fp, X0, U)
    assert esc["step"] == 0, esc
    assert esc["interval"] == 0, esc


@pytest.mark.parametrize("limit", [20.0, 20.4])
def test_speed_limit_straddle_contains_both_branches(limit: float) -> None:
    """A speed set straddling MAX_SPEED: just under gains a*dt, just over is pulled back
    (below the unsaturated branch's lower bound, so a model without the clip escapes)."""
    params = BicycleParams.highway_env(speed_range=(0.0, limit), steering_max_rad=math.pi / 6)
    init = Interval.from_center_radius([0, 0, 0, 20.95], [0.5, 0.2, 0.02, 1.05])
    u = Interval([4.0, -0.05], [5.0, 0.05])
    fp = reach_bicycle(init, u, 3, params=params)
    X0, U = sample_cases(init, u, 3, N_TRAJ)
    esc = count_escapes(fp, X0, U)
    assert esc == {"step": 0, "interval": 0, "points": esc["points"]}


def test_whole_set_above_speed_limit() -> None:
    params = BicycleParams.highway_env(speed_range=(0.0, 15.0))
    init = Interval.from_center_radius([0, 0, 0, 20.0], [0.5, 0.2, 0.02, 1.0])
    u = Interval([-5.0, -0.1], [5.0, 0.1])
    fp = reach_bicycle(init, u, 2, params=params)
    X0, U = sample_cases(init, u, 2, N_TRAJ)
    assert count_escapes(fp, X0, U)["step"] == 0


def test_split_inputs_full_actuator_box() -> None:
    init = Interval.from_center_radius([0, 0, 0, 20.0], [0.5, 0.2, 0.02, 0.5])
    u = Interval([-5.0, -math.pi / 6], [5.0, math.pi / 6])
    fp = reach_bicycle(init, u, 1, params=PARAMS, input_splits=(2, 16))
    assert fp.pieces == 32
    X0, U = sample_cases(init, u, 1, N_TRAJ)
    esc = count_escapes(fp, X0, U)
    assert esc["step"] == 0 and esc["interval"] == 0, esc


def test_union_of_split_pieces_contains_highway_env_trajectories() -> None:
    """``Flowpipe.piece_sets``: every trajectory (inputs anywhere in the full box, switching
    between pieces from period to period) lies in some piece at every sub-step."""
    from .oracle import run_highway_env

    init = Interval.from_center_radius([0, 0, 0, 20.0], [0.5, 0.2, 0.02, 0.5])
    u = Interval([-2.0, -0.05], [2.0, 0.05])
    fp = reach_bicycle(init, u, 2, params=PARAMS, input_splits=(1, 3))
    assert fp.pieces == 9 and fp.piece_sets is not None and len(fp.piece_sets) == len(fp.step_sets)
    X0, U = sample_cases(init, u, 2, N_TRAJ)
    traj = run_highway_env(X0, U, fp.substeps, fp.dt_s, fp.params)
    for j in range(traj.shape[1]):
        inside = np.zeros(traj.shape[0], dtype=bool)
        for Z in fp.piece_sets[j]:
            inside |= Z.contains_points(traj[:, j], tol=1e-9)
        assert inside.all(), (j, int((~inside).sum()))
    # the union is tighter than the merged set: every piece lies in the merged set's hull
    h = fp.final_set.interval_hull()
    for Z in fp.piece_sets[-1]:
        zh = Z.interval_hull()
        assert np.all(zh.lower >= h.lower - 1e-9) and np.all(zh.upper <= h.upper + 1e-9)


def test_closed_loop_correlated_input() -> None:
    """A state-feedback input set sharing generators with the state set (steering toward y=0)."""
    init = Interval.from_center_radius([0, 1.0, 0, 20.0], [0.5, 0.5, 0.02, 0.5])
    gain = -0.02

    def feedback(S):  # delta = gain * y + own noise
        p = S.num_generators
        G = np.zeros((2, p + 2))
        G[1, :p] = gain * S.generators[1]
        G[0, p] = 0.5
        G[1, p + 1] = 0.005
        return br.CorrelatedInputSet(br.Zonotope([0.0, gain * S.center[1]], G), shared=p)

    fp = reach_bicycle(init, feedback, 3, params=PARAMS)
    # the oracle: the same feedback on each concrete state at each period start
    X0, _ = sample_cases(init, Interval([-0.5, -0.005], [0.5, 0.005]), 1, 400)
    rng = np.random.default_rng(3)
    from .oracle import run_highway_env

    escapes = 0
    for x0 in X0:
        state = x0
        for k in range(3):
            u = np.array([[rng.choice([-0.5, 0.5]), gain * state[1] + rng.choice([-0.005, 0.005])]])
            traj = run_highway_env(state[None], u[None], 5, 0.1, PARAMS)[0]
            for j in range(6):
                escapes += int(not fp.step_sets[5 * k + j].contains_points(traj[j][None])[0])
            state = traj[-1]
    assert escapes == 0


def test_canary_without_remainder_is_caught(monkeypatch: pytest.MonkeyPatch) -> None:
    """The same soundness check must fail when the Lagrange remainder is dropped."""
    monkeypatch.setattr(substep, "_REMAINDER_SCALE", 0.0)
    init = Interval.from_center_radius([0, 0, 0, 20.0], [0.5, 0.2, 0.02, 0.5])
    u = Interval([-2.0, -0.05], [2.0, 0.05])
    fp = reach_bicycle(init, u, 4, params=PARAMS)
    X0, U = sample_cases(init, u, 4, N_TRAJ)
    esc = count_escapes(fp, X0, U)
    assert esc["step"] > 0


def test_canary_continuous_without_remainder_is_caught(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(substep, "_REMAINDER_SCALE", 0.0)
    init = Interval.from_center_radius([0, 0, 0, 20.0], [0.5, 0.2, 0.02, 0.5])
    u = Interval([-2.0, -0.05], [2.0, 0.05])
    fp = reach_bicycle(init, u, 4, params=PARAMS, integration="continuous")
    X0, U = sample_cases(init, u, 4, N_TRAJ)
    assert count_escapes(fp, X0, U)["step"] > 0


def test_max_linear_given_matches_an_lp() -> None:
    """The exact one-constraint LP behind the speed-saturation bound, against HiGHS."""
    from scipy.optimize import linprog

    from reach.solve.substep import _max_linear_given

    rng = np.random.default_rng(7)
    for _ in range(300):
        p = int(rng.integers(1, 6))
        f, g = rng.normal(size=p), rng.normal(size=p)
        h, fc = float(rng.normal() * 2), float(rng.normal())
        lp = linprog(-f, A_ub=g[None], b_ub=[h], bounds=[(-1, 1)] * p)
        mine = _max_linear_given(fc, f, g, h)
        if lp.status == 2:
            assert mine == -np.inf
        else:
            assert fc - lp.fun - 1e-9 <= mine <= fc - lp.fun + 1e-6


@st.composite
def _straddling_cases(draw: st.DrawFn) -> dict:
    """A correlated speed set across MAX_SPEED or MIN_SPEED (or both, when wider than the
    range) with a held acceleration set, over 1-4 periods."""
    lo_lim, hi_lim = draw(st.sampled_from([(0.0, 20.0), (0.0, 15.0), (-2.0, 1.0)]))
    limit = draw(st.sampled_from([lo_lim, hi_lim]))
    v0 = limit + draw(st.floats(-1.2, 1.2))
    rng = np.random.default_rng(draw(st.integers(0, 2**31 - 1)))
    G = np.diag([0.3, 0.1, 0.01, draw(st.floats(0.02, 1.5))])
    G = np.hstack([G, rng.normal(scale=[0.3, 0.05, 0.005, draw(st.floats(0.0, 0.6))], size=(2, 4)).T])
    a_lo = draw(st.floats(-5.0, 5.0))
    a_hi = min(5.0, a_lo + draw(st.floats(0.0, 4.0)))
    return {
        "params": BicycleParams.highway_env(speed_range=(lo_lim, hi_lim), steering_max_rad=math.pi / 6),
        "initial": Zonotope(np.array([0.0, 0.0, 0.0, v0]), G),
        "inputs": Interval([a_lo, -0.05], [a_hi, 0.05]),
        "periods": draw(st.integers(1, 4)),
    }


@settings(max_examples=25, deadline=None)
@given(_straddling_cases())
def test_straddling_a_speed_limit_contains_highway_env(case: dict) -> None:
    """The clip's correction for a set across a speed limit (``substep._straddle``: it keeps
    the dependence on the state) against highway-env's ``Vehicle`` at the set's vertices with
    bang-bang and uniform accelerations."""
    fp = reach_bicycle(case["initial"], case["inputs"], case["periods"], params=case["params"])
    X0, U = sample_cases(case["initial"], case["inputs"], case["periods"], 400)
    esc = count_escapes(fp, X0, U)
    assert esc["step"] == 0 and esc["interval"] == 0, esc


def test_speed_set_at_the_limit_keeps_its_lower_bound() -> None:
    """Tightness: from v in [19.75, 20.25] (MAX_SPEED 20) under +0.5 m/s^2 highway-env's speed
    stays in [20.0, 20.13] for 2 s; an independent clip correction per sub-step let the lower
    bound fall to 13.6 m/s, the state-dependent one keeps it above 18.4 (and x within 1.4 m)."""
    params = BicycleParams.highway_env(speed_range=(0.0, 20.0))
    init = Zonotope(np.array([0.0, 0.0, 0.0, 20.0]), np.diag([0.1, 0.1, 0.01, 0.25]))
    fp = reach_bicycle(init, Interval([0.5, 0.0], [0.5, 0.0]), 4, params=params)
    h = fp.final_set.interval_hull()
    assert h.lower[3] >= 18.4 and h.upper[3] <= 21.3, (h.lower[3], h.upper[3])
    assert h.lower[0] >= 38.4, h.lower[0]
    X0, U = sample_cases(init, Interval([0.5, 0.0], [0.5, 0.0]), 4, 200)
    assert count_escapes(fp, X0, U)["step"] == 0
