"""Hypothesis strategies for sets and reachability cases."""

from __future__ import annotations

import math

import numpy as np
from hypothesis import strategies as st

from reach import Interval, Zonotope

finite = st.floats(min_value=-10.0, max_value=10.0, allow_nan=False, allow_infinity=False)


@st.composite
def zonotopes(draw: st.DrawFn, dim: int | None = None, max_generators: int = 6) -> Zonotope:
    n = dim if dim is not None else draw(st.integers(1, 4))
    p = draw(st.integers(0, max_generators))
    c = np.array(draw(st.lists(finite, min_size=n, max_size=n)))
    G = np.array(draw(st.lists(finite, min_size=n * p, max_size=n * p))).reshape(n, p)
    return Zonotope(c, G)


@st.composite
def intervals(draw: st.DrawFn, dim: int | None = None) -> Interval:
    n = dim if dim is not None else draw(st.integers(1, 4))
    c = np.array(draw(st.lists(finite, min_size=n, max_size=n)))
    r = np.array(draw(st.lists(st.floats(0.0, 5.0), min_size=n, max_size=n)))
    return Interval.from_center_radius(c, r)


@st.composite
def directions(draw: st.DrawFn, dim: int) -> np.ndarray:
    d = np.array(draw(st.lists(st.floats(-1.0, 1.0), min_size=dim, max_size=dim)))
    if np.linalg.norm(d) < 1e-3:
        d = np.eye(dim)[0]
    return d


@st.composite
def reach_cases(draw: st.DrawFn) -> dict:
    """An initial box or zonotope around a random state, an input box inside the actuator
    box, and 1-4 periods (the issue's ranges: speed 0-40 m/s, heading +-0.3 rad; widths up
    to 2 m, 0.5 m, 0.05 rad, 2 m/s; accel +-5 m/s^2, steering +-pi/6)."""
    speed = draw(st.floats(0.0, 40.0))
    heading = draw(st.floats(-0.3, 0.3))
    x, y = draw(st.floats(-50, 50)), draw(st.floats(-8, 8))
    rad = np.array(
        [
            draw(st.floats(1e-3, 1.0)),
            draw(st.floats(1e-3, 0.25)),
            draw(st.floats(1e-4, 0.025)),
            draw(st.floats(1e-3, 1.0)),
        ]
    )
    center = np.array([x, y, heading, speed])
    as_zonotope = draw(st.booleans())
    if as_zonotope:
        # a rotated box: mix (x, y) and (heading, speed) generators
        ang = draw(st.floats(-math.pi / 4, math.pi / 4))
        R = np.array([[math.cos(ang), -math.sin(ang)], [math.sin(ang), math.cos(ang)]])
        G = np.zeros((4, 4))
        G[:2, :2] = R @ np.diag(rad[:2])
        G[2:, 2:] = np.diag(rad[2:])
        G[3, 2] = draw(st.floats(-0.5, 0.5)) * rad[3]
        initial: Zonotope = Zonotope(center, G)
    else:
        initial = Interval.from_center_radius(center, rad)
    a_lo = draw(st.floats(-5.0, 5.0))
    a_hi = draw(st.floats(a_lo, 5.0))
    smax = math.pi / 6
    d_lo = draw(st.floats(-smax, smax))
    d_w = draw(st.floats(0.0, 0.3))
    d_hi = min(d_lo + d_w, smax)
    inputs = Interval([a_lo, d_lo], [a_hi, d_hi])
    periods = draw(st.integers(1, 4))
    return {"initial": initial, "inputs": inputs, "periods": periods}
