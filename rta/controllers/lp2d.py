"""The 2-D linear program of ORCA: the velocity nearest a preferred one, inside a disc, under
hard half-plane constraints — incremental, in the manner of RVO2's ``linearProgram1/2/3``
(van den Berg, Guy, Lin & Manocha, "Reciprocal n-body collision avoidance", 2011).

A constraint is a directed line ``(point, direction)``; the permitted side is to its left:
``cross(direction, v - point) >= 0``.

* :func:`solve_on_line` (linearProgram1): optimise along one line, clipped by the disc and by
  the earlier lines.
* :func:`solve` (linearProgram2): add the lines one at a time; when the current optimum
  violates a line, re-optimise on that line. Exact for the Euclidean-distance objective
  (the optimum of a convex problem whose constraint becomes active lies on it).
* :func:`least_violation` (linearProgram3): when the constraints are infeasible, the velocity
  minimising the largest violation (signed distance to the lines).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from reach.errors import InvalidInputError

__all__ = ["Line", "LPResult", "solve", "solve_on_line", "least_violation", "cross"]

EPS = 1e-10
PARALLEL_EPS = 1e-6


def cross(a: np.ndarray, b: np.ndarray) -> float:
    """The 2-D cross product ``a_x b_y - a_y b_x``."""
    return float(a[0] * b[1] - a[1] * b[0])


@dataclass(frozen=True)
class Line:
    """A directed line; velocities to its left (``cross(direction, v - point) >= 0``) are permitted.

    ``direction`` is normalised on construction.
    """

    point: np.ndarray
    direction: np.ndarray

    def __post_init__(self) -> None:
        p = np.asarray(self.point, dtype=float).reshape(-1)
        d = np.asarray(self.direction, dtype=float).reshape(-1)
        if p.shape != (2,) or d.shape != (2,) or not (np.all(np.isfinite(p)) and np.all(np.isfinite(d))):
            raise InvalidInputError(f"Line: expected finite 2-vectors, got point {p.tolist()}, direction {d.tolist()}")
        n = float(np.hypot(d[0], d[1]))
        if n <= 0:
            raise InvalidInputError("Line: expected a non-zero direction")
        object.__setattr__(self, "point", p)
        object.__setattr__(self, "direction", d / n)

    @classmethod
    def from_halfplane(cls, normal: Sequence[float] | np.ndarray, offset: float) -> Line:
        """The half-plane ``normal . v <= offset`` as a directed line."""
        n = np.asarray(normal, dtype=float)
        nn = float(np.hypot(n[0], n[1]))
        if nn <= 0:
            raise InvalidInputError("Line.from_halfplane: expected a non-zero normal")
        n = n / nn
        point = n * (offset / nn)
        # permitted side n.v <= offset is to the left of direction d when cross(d, n) < 0
        return cls(point=point, direction=np.array([-n[1], n[0]]))

    def violation(self, v: np.ndarray) -> float:
        """Signed distance of ``v`` into the forbidden side (> 0: violated)."""
        return cross(self.direction, self.point - v)


@dataclass(frozen=True)
class LPResult:
    feasible: bool
    velocity: np.ndarray
    failed_line: int  # len(lines) when feasible


def solve_on_line(
    lines: Sequence[Line], i: int, radius: float, v_opt: np.ndarray, direction_opt: bool
) -> np.ndarray | None:
    """Optimise on line ``i`` within the disc and the lines before ``i`` (linearProgram1).

    Returns the optimum, or ``None`` when that part of the line is empty.
    """
    li = lines[i]
    p, d = li.point, li.direction
    dot = float(p @ d)
    disc = dot * dot + radius * radius - float(p @ p)
    if disc < 0.0:
        return None
    sq = math.sqrt(disc)
    t_lo, t_hi = -dot - sq, -dot + sq
    for j in range(i):
        lj = lines[j]
        denom = cross(lj.direction, d)  # permitted: numer + t denom >= 0
        numer = cross(lj.direction, p - lj.point)
        if abs(denom) <= EPS:
            if numer < -EPS:
                return None
            continue
        t = -numer / denom
        if denom > 0:
            t_lo = max(t_lo, t)
        else:
            t_hi = min(t_hi, t)
        if t_lo > t_hi:
            return None
    if direction_opt:
        t = t_hi if float(v_opt @ d) > 0 else t_lo
    else:
        t = min(max(float(d @ (v_opt - p)), t_lo), t_hi)
    return p + t * d


def solve(
    lines: Sequence[Line], radius: float, v_opt: Sequence[float] | np.ndarray, direction_opt: bool = False
) -> LPResult:
    """The permitted velocity nearest ``v_opt`` with ``|v| <= radius`` (linearProgram2).

    With ``direction_opt``, ``v_opt`` is a unit direction to maximise instead.
    """
    vo = np.asarray(v_opt, dtype=float)
    if radius <= 0 or not math.isfinite(radius):
        raise InvalidInputError(f"lp2d.solve: expected a positive radius, got {radius!r}")
    if direction_opt:
        result = vo * radius
    elif float(vo @ vo) > radius * radius:
        result = vo / float(np.hypot(vo[0], vo[1])) * radius
    else:
        result = vo.copy()
    for i, li in enumerate(lines):
        if li.violation(result) > EPS:
            r = solve_on_line(lines, i, radius, vo, direction_opt)
            if r is None:
                return LPResult(False, result, i)
            result = r
    return LPResult(True, result, len(lines))


def least_violation(
    lines: Sequence[Line], radius: float, start: Sequence[float] | None = None, begin: int = 0
) -> tuple[np.ndarray, float]:
    """The velocity in the disc minimising the largest violation of ``lines`` (linearProgram3).

    Returns ``(velocity, largest violation)``.
    """
    result = np.zeros(2) if start is None else np.asarray(start, dtype=float).copy()
    distance = 0.0
    for i in range(begin, len(lines)):
        li = lines[i]
        if li.violation(result) > distance + EPS:
            proj: list[Line] = []
            for j in range(i):
                lj = lines[j]
                det = cross(li.direction, lj.direction)
                if abs(det) <= PARALLEL_EPS:  # (near-)parallel: the intersection is ill-conditioned
                    if float(li.direction @ lj.direction) > 0:
                        continue  # same direction: j is implied
                    point = 0.5 * (li.point + lj.point)
                else:
                    point = li.point + (cross(lj.direction, li.point - lj.point) / det) * li.direction
                direction = lj.direction - li.direction
                if float(np.hypot(direction[0], direction[1])) <= EPS:
                    continue
                proj.append(Line(point, direction))
            normal_dir = np.array([-li.direction[1], li.direction[0]])
            r = solve(proj, radius, normal_dir, direction_opt=True)
            if r.feasible:
                result = r.velocity
            distance = li.violation(result)
    norm = float(np.hypot(result[0], result[1]))
    if norm > radius:  # rounding on ill-conditioned intersections: back onto the disc
        result = result * (radius / norm)
    worst = max((ln.violation(result) for ln in lines), default=0.0)
    return result, max(worst, 0.0)
