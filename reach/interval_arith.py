"""Scalar interval arithmetic on ``(lo, hi)`` float pairs, for bounding Lagrange remainders.

Each function returns an enclosure of the exact range of the operation over its interval
arguments (``lo <= hi``). Rounding is not directed; callers add a relative margin where a
bound feeds a guarantee (see ``reach.solve.bicycle_reach``).
"""

from __future__ import annotations

import math

__all__ = ["iadd", "imul", "iscale", "isin", "icos", "isq", "iabs_max"]

Ival = tuple[float, float]
_TWO_PI = 2.0 * math.pi


def iadd(*ivals: Ival) -> Ival:
    """``a + b + ...``. Exact."""
    return (sum(v[0] for v in ivals), sum(v[1] for v in ivals))


def iscale(k: float, a: Ival) -> Ival:
    """``k * a`` for a scalar ``k``. Exact."""
    lo, hi = k * a[0], k * a[1]
    return (lo, hi) if lo <= hi else (hi, lo)


def imul(a: Ival, b: Ival) -> Ival:
    """``a * b``. Exact range of the product of independent factors."""
    p = (a[0] * b[0], a[0] * b[1], a[1] * b[0], a[1] * b[1])
    return (min(p), max(p))


def isq(a: Ival) -> Ival:
    """``a ** 2``. Exact."""
    lo, hi = a
    if lo >= 0:
        return (lo * lo, hi * hi)
    if hi <= 0:
        return (hi * hi, lo * lo)
    return (0.0, max(lo * lo, hi * hi))


def icos(a: Ival) -> Ival:
    """``cos(a)``. Exact range: extrema at the endpoints or at multiples of pi inside."""
    lo, hi = a
    if hi - lo >= _TWO_PI:
        return (-1.0, 1.0)
    c1, c2 = math.cos(lo), math.cos(hi)
    out_lo, out_hi = min(c1, c2), max(c1, c2)
    # maxima at 2k*pi, minima at (2k+1)*pi
    k = math.ceil(lo / math.pi)
    while k * math.pi <= hi:
        if k % 2 == 0:
            out_hi = 1.0
        else:
            out_lo = -1.0
        k += 1
    return (out_lo, out_hi)


def isin(a: Ival) -> Ival:
    """``sin(a)`` = ``cos(a - pi/2)``. Exact range."""
    lo, hi = a
    if hi - lo >= _TWO_PI:
        return (-1.0, 1.0)
    s1, s2 = math.sin(lo), math.sin(hi)
    out_lo, out_hi = min(s1, s2), max(s1, s2)
    # maxima at pi/2 + 2k*pi, minima at -pi/2 + 2k*pi: i.e. at pi/2 + k*pi
    k = math.ceil((lo - math.pi / 2) / math.pi)
    while math.pi / 2 + k * math.pi <= hi:
        if k % 2 == 0:
            out_hi = 1.0
        else:
            out_lo = -1.0
        k += 1
    return (out_lo, out_hi)


def iabs_max(a: Ival) -> float:
    """``max |a|``."""
    return max(abs(a[0]), abs(a[1]))
