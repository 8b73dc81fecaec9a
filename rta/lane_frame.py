"""A lane's geometry as the lane-following backup (:mod:`rta.backup_lane`) reads it: at a point,
the progress along the lane, the lateral offset, the lane's heading and its curvature; over a box
of positions, sound interval enclosures of those and of their partial derivatives.

Two kinds of frame cover highway-env's analytic lanes:

- :class:`ArcFrame` (``CircularLane``): with ``d = p - centre``, ``rho = |d|``, ``phi =
  atan2(d_y, d_x)``: lateral ``r = dir (R - rho)`` and lane heading ``theta = phi + dir pi / 2``
  (highway-env's ``local_coordinates`` and ``heading_at``; its ``s`` wraps the angle half a turn
  from ``start_phase``, which changes ``theta`` by whole turns only), curvature ``dir / R``. The
  progress used to pick the lane of a chain is read with the angle centred on the arc's middle,
  ``L/2 + dir R wrap(phi - phi_mid)``, so a point just past either end reads past that end
  (not wrapped to the far side, as highway-env's ``s`` does on an arc longer than half a turn).
- :class:`BaseFrame` (``StraightLane``, ``SineLane``): along the straight base ``u = (p - start)
  . d``, ``w = (p - start) . n``, the centre line ``g(u) = A sin(omega u + phase)`` (``A = 0``:
  straight): ``r = w - g(u)``, ``theta = theta_0 + atan(g'(u))``, curvature of the centre line
  ``kappa(u) = g'' / (1 + g'^2)^(3/2)`` (per metre of arc), progress ``u``.

The box enclosures (:meth:`box`) are interval arithmetic on these closed forms: the angle of a box
seen from an arc's centre spans the angles of its corners (a convex set not containing the centre
subtends an arc attained at its vertices), ``rho`` between the box's distance and its farthest
corner; ``None`` where the box holds the arc's centre (the angle is undefined there).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from reach.errors import InvalidInputError
from reach.interval_arith import iadd, icos, imul, iscale, isin, isq

__all__ = ["ArcFrame", "BaseFrame", "FrameBox", "frame_of", "wrap_angle", "idiv", "isqrt", "ipow"]

Ival = tuple[float, float]
_TWO_PI = 2.0 * math.pi


def wrap_angle(a: float) -> float:
    """highway-env's ``utils.wrap_to_pi``: ``((a + pi) mod 2 pi) - pi``, in ``[-pi, pi)``."""
    return ((a + math.pi) % _TWO_PI) - math.pi


def idiv(a: Ival, b: Ival) -> Ival:
    """``a / b`` for ``b`` not containing 0."""
    if b[0] <= 0.0 <= b[1]:
        raise InvalidInputError(f"idiv: expected a divisor interval without 0, got {b!r}")
    return imul(a, (1.0 / b[1], 1.0 / b[0]))


def isqrt(a: Ival) -> Ival:
    return (math.sqrt(max(a[0], 0.0)), math.sqrt(max(a[1], 0.0)))


def ipow(a: Ival, e: float) -> Ival:
    """``a ** e`` for ``a >= 0`` (monotone in ``a``; ``e`` of either sign)."""
    lo, hi = a[0] ** e, a[1] ** e
    return (min(lo, hi), max(lo, hi))


@dataclass(frozen=True)
class FrameBox:
    """Enclosures over a box of positions (and a range of the look-ahead point ``u + tau v``).

    ``progress``: the chain-selection progress; ``r``: the lateral offset; ``theta``: the lane heading at the projection
    (unwrapped around the box centre's value); ``kappa``: the curvature at the look-ahead point;
    ``r_x, r_y``: the lateral offset's partials; ``th_x, th_y``: the heading's; ``k_x, k_y, k_v``:
    the look-ahead curvature's (per unit of ``x``, ``y`` and speed)."""

    progress: Ival
    r: Ival
    theta: Ival
    kappa: Ival
    r_x: Ival
    r_y: Ival
    th_x: Ival
    th_y: Ival
    k_x: Ival
    k_y: Ival
    k_v: Ival


@dataclass(frozen=True)
class ArcFrame:
    """A ``CircularLane`` (see the module docstring)."""

    center: tuple[float, float]
    radius: float
    direction: int
    start_phase: float
    length: float

    @property
    def phi_mid(self) -> float:
        return self.start_phase + self.direction * self.length / (2.0 * self.radius)

    def curvature(self, x: float, y: float, v: float, tau: float) -> float:
        return self.direction / self.radius

    def progress(self, x: float, y: float) -> float:
        phi = math.atan2(y - self.center[1], x - self.center[0])
        return 0.5 * self.length + self.direction * self.radius * wrap_angle(phi - self.phi_mid)

    def point(self, x: float, y: float) -> tuple[float, float]:
        """``(r, theta)`` by the closed form (``theta`` within a whole turn of highway-env's)."""
        dx, dy = x - self.center[0], y - self.center[1]
        return self.direction * (self.radius - math.hypot(dx, dy)), math.atan2(dy, dx) + self.direction * math.pi / 2

    def box(self, lo: np.ndarray, hi: np.ndarray, v: Ival, tau: float) -> FrameBox | None:
        cx, cy = self.center
        dx: Ival = (float(lo[0]) - cx, float(hi[0]) - cx)
        dy: Ival = (float(lo[1]) - cy, float(hi[1]) - cy)
        # the box's nearest point to the centre: the origin clamped into it
        rho_min = math.hypot(min(max(0.0, dx[0]), dx[1]), min(max(0.0, dy[0]), dy[1]))
        corners = [(a, b) for a in dx for b in dy]
        rho_max = max(math.hypot(a, b) for a, b in corners)
        if rho_min <= 1e-6 * (1.0 + self.radius):
            return None
        mx, my = 0.5 * (dx[0] + dx[1]), 0.5 * (dy[0] + dy[1])
        phi_c = math.atan2(my, mx)
        rel = [wrap_angle(math.atan2(b, a) - phi_c) for a, b in corners]
        span = (min(rel), max(rel))
        eps = 1e-12 * (1.0 + abs(phi_c))
        span = (span[0] - eps, span[1] + eps)
        theta = (phi_c + self.direction * math.pi / 2 + span[0], phi_c + self.direction * math.pi / 2 + span[1])
        a_mid = wrap_angle(phi_c - self.phi_mid)
        a_lo, a_hi = a_mid + span[0], a_mid + span[1]
        if a_lo < -math.pi or a_hi >= math.pi:  # straddles the cut opposite the arc's middle
            half = math.pi * self.radius
            progress: Ival = (0.5 * self.length - half, 0.5 * self.length + half)
        else:
            s1 = 0.5 * self.length + self.direction * self.radius * a_lo
            s2 = 0.5 * self.length + self.direction * self.radius * a_hi
            progress = (min(s1, s2), max(s1, s2))
        inv_rho = (1.0 / rho_max, 1.0 / rho_min)
        d = float(self.direction)
        # polar partials (phi over the box's angular span, tighter than d_x / rho products):
        # r = d (R - rho): r_x = -d cos(phi), r_y = -d sin(phi); theta = phi + const:
        # th_x = -sin(phi) / rho, th_y = cos(phi) / rho
        phi = (phi_c + span[0], phi_c + span[1])
        cphi, sphi = icos(phi), isin(phi)
        r_x = iscale(-d, cphi)
        r_y = iscale(-d, sphi)
        th_x = iscale(-1.0, imul(sphi, inv_rho))
        th_y = imul(cphi, inv_rho)
        k = d / self.radius
        z: Ival = (0.0, 0.0)
        r = (d * (self.radius - rho_max), d * (self.radius - rho_min)) if d > 0 else \
            (d * (self.radius - rho_min), d * (self.radius - rho_max))
        return FrameBox(progress, r, theta, (k, k), r_x, r_y, th_x, th_y, z, z, z)


@dataclass(frozen=True)
class BaseFrame:
    """A ``StraightLane`` (``amplitude = 0``) or a ``SineLane`` (see the module docstring)."""

    start: tuple[float, float]
    direction: tuple[float, float]
    heading0: float
    amplitude: float
    pulsation: float
    phase: float
    length: float

    def _uw(self, x: float, y: float) -> tuple[float, float]:
        ex, ey = x - self.start[0], y - self.start[1]
        d0, d1 = self.direction
        return ex * d0 + ey * d1, -ex * d1 + ey * d0

    def progress(self, x: float, y: float) -> float:
        return self._uw(x, y)[0]

    def _kappa(self, u: float) -> float:
        A, w = self.amplitude, self.pulsation
        g1 = A * w * math.cos(w * u + self.phase)
        g2 = -A * w * w * math.sin(w * u + self.phase)
        return g2 / (1.0 + g1 * g1) ** 1.5

    def curvature(self, x: float, y: float, v: float, tau: float) -> float:
        return self._kappa(self._uw(x, y)[0] + tau * v)

    def point(self, x: float, y: float) -> tuple[float, float]:
        u, w = self._uw(x, y)
        A, om = self.amplitude, self.pulsation
        return w - A * math.sin(om * u + self.phase), self.heading0 + math.atan(A * om * math.cos(om * u + self.phase))

    def box(self, lo: np.ndarray, hi: np.ndarray, v: Ival, tau: float) -> FrameBox:
        d0, d1 = self.direction
        cx, cy = 0.5 * (float(lo[0]) + float(hi[0])), 0.5 * (float(lo[1]) + float(hi[1]))
        rx, ry = 0.5 * (float(hi[0]) - float(lo[0])), 0.5 * (float(hi[1]) - float(lo[1]))
        uc = self._uw(cx, cy)[0]
        ur = abs(d0) * rx + abs(d1) * ry
        ur = ur + 1e-12 * (1.0 + abs(uc) + ur)
        u: Ival = (uc - ur, uc + ur)
        ul = iadd(u, iscale(tau, v))
        A, om, ph = self.amplitude, self.pulsation, self.phase
        c_u = icos((om * u[0] + ph, om * u[1] + ph)) if om >= 0 else icos((om * u[1] + ph, om * u[0] + ph))
        s_u = isin((om * u[0] + ph, om * u[1] + ph)) if om >= 0 else isin((om * u[1] + ph, om * u[0] + ph))
        g1 = iscale(A * om, c_u)
        g2 = iscale(-A * om * om, s_u)
        q = iadd((1.0, 1.0), isq(g1))
        theta = iadd((self.heading0, self.heading0), (math.atan(g1[0]), math.atan(g1[1])))
        dth = idiv(g2, q)  # d theta / du = g'' / (1 + g'^2)
        # at the look-ahead point: kappa = g''/q^1.5, kappa' = g'''/q^1.5 - 3 g' g''^2 / q^2.5
        lo_a, hi_a = (om * ul[0] + ph, om * ul[1] + ph) if om >= 0 else (om * ul[1] + ph, om * ul[0] + ph)
        c_l, s_l = icos((lo_a, hi_a)), isin((lo_a, hi_a))
        h1, h2, h3 = iscale(A * om, c_l), iscale(-A * om * om, s_l), iscale(-A * om ** 3, c_l)
        ql = iadd((1.0, 1.0), isq(h1))
        kappa = imul(h2, ipow(ql, -1.5))
        dk = iadd(imul(h3, ipow(ql, -1.5)), iscale(-3.0, imul(imul(h1, isq(h2)), ipow(ql, -2.5))))
        # r = w - g(u): r_x = -d1 - g'(u) d0, r_y = d0 - g'(u) d1
        r_x = iadd((-d1, -d1), iscale(-d0, g1))
        r_y = iadd((d0, d0), iscale(-d1, g1))
        wc, wr = self._uw(cx, cy)[1], abs(d1) * rx + abs(d0) * ry
        wr = wr + 1e-12 * (1.0 + abs(wc) + wr)
        r = iadd((wc - wr, wc + wr), iscale(-A, s_u))
        return FrameBox(u, r, theta, kappa, r_x, r_y, iscale(d0, dth), iscale(d1, dth),
                        iscale(d0, dk), iscale(d1, dk), iscale(tau, dk))


def frame_of(kind: str, lane: Any, name: str = "lane") -> ArcFrame | BaseFrame:
    """The frame of a highway-env lane object of class ``kind`` (``StraightLane``, ``SineLane``
    or ``CircularLane``; any other is refused by name)."""
    if kind == "CircularLane":
        return ArcFrame((float(lane.center[0]), float(lane.center[1])), float(lane.radius), int(lane.direction),
                        float(lane.start_phase), float(lane.length))
    if kind in ("StraightLane", "SineLane"):
        sine = kind == "SineLane"
        return BaseFrame((float(lane.start[0]), float(lane.start[1])),
                         (float(lane.direction[0]), float(lane.direction[1])), float(lane.heading),
                         float(lane.amplitude) if sine else 0.0, float(lane.pulsation) if sine else 0.0,
                         float(lane.phase) if sine else 0.0, float(lane.length))
    raise InvalidInputError(f"frame_of: expected a StraightLane, SineLane or CircularLane for {name}, got {kind!r}")
