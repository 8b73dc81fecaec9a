"""Sound polygons of one lane's region: an OUTER polygon that contains it and an INNER one
contained in it, each chord's error bounded analytically (no sampling argument).

A lane's region is ``{position(s, r): 0 <= s <= length, |r| <= width(s) / 2}`` in highway-env's
own lane coordinates (the numbers of ``lane.position``; the lane objects of
:mod:`rta.road_network` are kept, so these polygons are built without the environment). Each
polygon is further offset by :data:`EPS_M` (outward for the outer, inward for the inner) so that
floating-point rounding of the boundary never decides a containment.

The margins, per kind (``tolerance_m`` caps each chord error by choosing the sampling step):

- ``StraightLane``: a rectangle, exact (only :data:`EPS_M`).
- ``CircularLane``: an annular sector of radii ``R -+ w/2``. A chord of a circle of radius
  ``rho`` over ``dtheta`` lies ``rho (1 - cos(dtheta / 2))`` (the sagitta) inside the arc. The
  OUTER polygon puts the outer arc's vertices at ``rho / cos(dtheta / 2)``: every chord is moved
  outward by exactly the sagitta (tangent to the arc); its inner arc's chords are inscribed (they
  fall into the hole, outside the region: sound). The INNER polygon is the mirror: inscribed
  chords on the outer arc, the inner arc's vertices at ``rho / cos(dtheta / 2)``. highway-env's
  ``CircularLane.local_coordinates`` reads the angle within half a turn of ``start_phase``
  (``wrap_to_pi``): on an arc longer than half a turn (racetrack-v0's ``('d', 'e', 0)``, 181 deg)
  it reads the last part at a negative ``s``, off the lane; the inner polygon stops half a turn
  from the start there (the outer still covers the whole arc).
- ``SineLane``: highway-env's lateral coordinate is measured across the straight base
  (``start`` to ``end``), so the region is the band ``g(u) - w/2 <= v <= g(u) + w/2`` over the
  base, ``g(u) = A sin(omega u + phase)``: its edges are graphs of ``g``. Linear interpolation
  of ``g`` over a step ``h`` errs by at most ``h^2 max|g''| / 8 = h^2 |A| omega^2 / 8``: the OUTER
  band widens each side by that bound, the INNER band narrows by it.
- ``PolyLaneFixedWidth`` / ``PolyLane``: the centre is an arc-length polyline ``c(s)`` through the
  lane's points and the heading is piecewise constant: pose ``i`` (at ``s_i = i`` metres, the
  samples of highway-env's ``LinearSpline2D``) points from sample ``p_i`` to ``p_{i+1}``, a chord
  of length ``l_i <= 1``. Since ``c`` has unit speed, every ``c(s)``, ``s in [s_i, s_{i+1}]``,
  lies in the ellipse with foci ``p_i, p_{i+1}`` and major axis 1, whose half-minor axis is
  ``b_i = sqrt(1/4 - l_i^2/4)`` (0 when no point of the polyline lies between the samples):
  the OUTER piece is the rectangle on that chord, half a metre either side of its midpoint along
  it and ``w_i/2 + b_i`` across (the last, partial piece: a rectangle around the disc holding
  ``c`` there). The INNER polygon is read in highway-env's ``local_coordinates`` frame (what
  ``on_lane`` uses; for poly lanes it is not the exact inverse of ``position``): rectangle ``i``
  is the pose's ``[0, l_i] x [-h_i, h_i]``. ``local_coordinates`` keeps the last pose ``j`` whose
  forward projection is ``>= 0``; a point of rectangle ``i`` re-read by pose ``i + 1`` (turned by
  ``alpha_i``) has ``|lat| <= h_i / cos(alpha_i)``, so ``h_i = (w_min / 2) cos(alpha_i)``; a
  rectangle that any later pose ``j >= i + 2`` would claim (checked exactly: a projection is
  linear, its maximum over a rectangle is at a corner) is left out of the inner polygon (sound:
  the inner polygon only shrinks).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from shapely.geometry import Polygon
from shapely.ops import unary_union

from reach.errors import InvalidInputError

__all__ = ["EPS_M", "lane_polygons", "sagitta_factor", "sine_margin", "circular_step"]

#: the floating-point guard added outward (outer) and inward (inner) to every polygon
EPS_M = 1e-6


def lane_polygons(kind: str, lane: Any, tolerance_m: float, name: str) -> tuple[Any, Any]:
    """``(outer, inner)`` shapely polygons of ``lane`` (a highway-env lane of class ``kind``)."""
    if not (isinstance(tolerance_m, (int, float)) and 0.0 < tolerance_m < math.inf):
        raise InvalidInputError(f"lane_polygons: expected tolerance_m a finite number > 0, got {tolerance_m!r}")
    build = {"StraightLane": _straight, "SineLane": _sine, "CircularLane": _circular,
             "PolyLaneFixedWidth": _poly, "PolyLane": _poly}.get(kind)
    if build is None:
        raise InvalidInputError(f"lane_polygons: expected a known lane kind for lane {name}, got {kind!r}")
    return build(lane, float(tolerance_m), name)


def _frame(lane: Any, u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Points ``start + u d + v n`` of a straight or sine lane's base frame."""
    return (np.asarray(lane.start, float)[None, :] + u[:, None] * np.asarray(lane.direction, float)[None, :]
            + v[:, None] * np.asarray(lane.direction_lateral, float)[None, :])


def _band(lane: Any, u: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> Polygon:
    """The polygon between the polylines ``(u, lo)`` and ``(u, hi)`` of the base frame."""
    ring = np.vstack([_frame(lane, u, hi), _frame(lane, u[::-1], lo[::-1])])
    return Polygon(ring)


def _half_width(lane: Any, name: str, margin: float = 0.0) -> float:
    hw = float(lane.width_at(0.0)) / 2
    if not hw - margin > 0.0:
        raise InvalidInputError(f"lane_polygons: expected lane {name} wider than twice its margin "
                                f"{margin:.3g} m, got width {2 * hw:.3g} m")
    return hw


def _straight(lane: Any, tol: float, name: str) -> tuple[Polygon, Polygon]:
    length, hw = float(lane.length), _half_width(lane, name, EPS_M)
    u_out, u_in = np.array([-EPS_M, length + EPS_M]), np.array([EPS_M, length - EPS_M])
    outer = _band(lane, u_out, np.full(2, -hw - EPS_M), np.full(2, hw + EPS_M))
    inner = _band(lane, u_in, np.full(2, -hw + EPS_M), np.full(2, hw - EPS_M))
    return outer, inner


def sine_margin(lane: Any, step_m: float) -> float:
    """The chord error of a sine lane's edge over ``step_m``: ``step^2 |A| omega^2 / 8``."""
    return step_m ** 2 * abs(float(lane.amplitude)) * float(lane.pulsation) ** 2 / 8


def _sine(lane: Any, tol: float, name: str) -> tuple[Polygon, Polygon]:
    length = float(lane.length)
    curv = abs(float(lane.amplitude)) * float(lane.pulsation) ** 2
    n = 1 if curv == 0.0 else max(1, math.ceil(length / math.sqrt(8 * tol / curv)))
    delta = sine_margin(lane, length / n)
    hw = _half_width(lane, name, delta + EPS_M)
    u = np.linspace(0.0, length, n + 1)
    g = float(lane.amplitude) * np.sin(float(lane.pulsation) * u + float(lane.phase))
    m = delta + EPS_M
    u_out, u_in = u.copy(), u.copy()
    u_out[0], u_out[-1], u_in[0], u_in[-1] = -EPS_M, length + EPS_M, EPS_M, length - EPS_M
    # the edge values at the moved end vertices: g is |A omega|-Lipschitz
    slope = abs(float(lane.amplitude) * float(lane.pulsation)) * EPS_M
    grow = np.full(n + 1, m)
    grow[[0, -1]] += slope
    outer = _band(lane, u_out, g - hw - grow, g + hw + grow)
    inner = _band(lane, u_in, g - hw + grow, g + hw - grow)
    return outer, inner


def circular_step(radius_m: float, tol: float) -> float:
    """The largest angle step whose sagitta-moved chord stays within ``tol`` of an arc of radius
    ``radius_m``: ``rho (1 / cos(dtheta / 2) - 1) <= tol``."""
    return 2 * math.acos(radius_m / (radius_m + tol))


def sagitta_factor(step_rad: float) -> float:
    """How far a vertex moves out (as a factor of its radius) so that the chord over
    ``step_rad`` is moved outward by the sagitta ``rho (1 - cos(step / 2))`` onto the tangent."""
    return 1.0 / math.cos(step_rad / 2)


def _circular(lane: Any, tol: float, name: str) -> tuple[Polygon, Polygon]:
    radius = float(lane.radius)
    hw = _half_width(lane, name, EPS_M)
    r_in, r_out = radius - hw, radius + hw
    if not r_in > 2 * EPS_M:
        raise InvalidInputError(f"lane_polygons: expected lane {name}'s inner edge radius > 0, got {r_in:.3g} m")
    a0, a1 = float(lane.start_phase), float(lane.end_phase)
    span = abs(a1 - a0)
    if not 0.0 < span < 2 * math.pi:
        raise InvalidInputError(f"lane_polygons: expected lane {name} an arc of (0, 2 pi) rad, got {span:.6g} rad")
    n = max(2, math.ceil(span / min(circular_step(r_out + EPS_M, tol), math.pi / 8)))
    c = np.asarray(lane.center, float)
    sgn = 1.0 if a1 > a0 else -1.0

    def arc(rho_out: float, rho_in: float, b0: float, b1: float, tangent_out: bool) -> Polygon:
        th = np.linspace(b0, b1, n + 1)
        grow = sagitta_factor(abs(th[1] - th[0]))  # the actual step's
        rho_out, rho_in = (rho_out * grow, rho_in) if tangent_out else (rho_out, rho_in * grow)
        ring_out = c + rho_out * np.column_stack([np.cos(th), np.sin(th)])
        ring_in = c + rho_in * np.column_stack([np.cos(th[::-1]), np.sin(th[::-1])])
        return Polygon(np.vstack([ring_out, ring_in]))

    # the end radial segments moved by at least EPS_M along the arc: outward (outer), inward
    # (inner); highway-env's local_coordinates reads an angle within half a turn of start_phase
    # (wrap_to_pi), so on a longer arc the inner polygon stops half a turn from its start
    d_out, d_in = EPS_M / r_out, EPS_M / r_in
    outer = arc(r_out + EPS_M, r_in - EPS_M, a0 - sgn * d_out, a1 + sgn * d_out, True)
    inner = arc(r_out - EPS_M, r_in + EPS_M, a0 + sgn * d_in, a0 + sgn * (min(span, math.pi) - d_in), False)
    return outer, inner


def _rect(p: np.ndarray, n: np.ndarray, t0: float, t1: float, h: float) -> np.ndarray:
    """The corners of ``{p + t n + r n_perp: t in [t0, t1], |r| <= h}``."""
    q = np.array([-n[1], n[0]])
    return np.array([p + t0 * n - h * q, p + t1 * n - h * q, p + t1 * n + h * q, p + t0 * n + h * q])


def _poly(lane: Any, tol: float, name: str) -> tuple[Any, Any]:
    curve = lane.curve
    s = np.asarray(curve.s_samples, float)
    pts = np.array([p.position for p in curve.poses], float)
    nrm = np.array([p.normal for p in curve.poses], float)
    length, m = float(lane.length), len(s)
    widths = np.array([float(lane.width_at(si)) for si in s])
    outer_parts, inner_parts = [], []
    for i in range(m):
        n, w = nrm[i], widths[i]
        if i < m - 1:
            ell = float(np.linalg.norm(pts[i + 1] - pts[i]))
            b = math.sqrt(max(0.25 - ell * ell / 4, 0.0))
            mid = (pts[i] + pts[i + 1]) / 2
            outer_parts.append(_rect(mid, n, -0.5 - EPS_M, 0.5 + EPS_M, w / 2 + b + EPS_M))
        else:
            lam = length - float(s[i])
            if lam <= 0.0:
                continue
            mid = (pts[i] + np.asarray(lane.position(length, 0.0), float)) / 2
            outer_parts.append(_rect(mid, n, -lam / 2 - EPS_M, lam / 2 + EPS_M, lam / 2 + w / 2 + EPS_M))
            ell = lam
        # inner: the pose's own rectangle, narrowed for a re-reading by pose i + 1
        nxt = nrm[min(i + 1, m - 1)]
        cos_a = float(np.clip(np.dot(n, nxt), -1.0, 1.0))
        if cos_a <= 0.0:
            continue
        w_min = float(min(widths[i:i + 3]))
        h = (w_min / 2) * cos_a - EPS_M
        if h <= 0.0 or ell <= 2 * EPS_M:
            continue
        rect = _rect(pts[i], n, EPS_M, ell - EPS_M, h)
        if i + 2 < m:  # no later pose j >= i + 2 may claim a point of it (max at a corner)
            proj = np.einsum("jd,kjd->kj", nrm[i + 2:], rect[:, None, :] - pts[None, i + 2:])
            if float(proj.max()) >= 0.0:
                continue
        inner_parts.append(rect)
    outer = unary_union([Polygon(r) for r in outer_parts])
    inner = unary_union([Polygon(r) for r in inner_parts]) if inner_parts else Polygon()
    return outer, inner
