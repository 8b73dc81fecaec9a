"""The velocity-space geometry and the kinematic ranges of ORCA-Drive
(:mod:`rta.controllers.orca_drive`): the velocity obstacle of a box as a convex polygon, the
nearest points of its boundary, the reachable speed and heading ranges of one period, the
yaw-to-steering law, and the weighted sampling fallback of Algorithm 1 (lines 13-18). Pure
functions of their arguments (the controller's configuration where one is needed)."""

from __future__ import annotations

import math

import numpy as np

from rta.controllers import lp2d
from rta.controllers.orca_config import OrcaDriveConfig

__all__ = [
    "box_obstacle_polygon",
    "convex_hull",
    "polygon_edges",
    "nearest_on_faces",
    "nearest_boundary",
    "speed_range",
    "heading_range",
    "steering_for",
    "fallback_velocity",
]


def box_obstacle_polygon(p: np.ndarray, hx: float, hy: float, w: np.ndarray, tau: float, s_max: float) -> np.ndarray:
    """Vertices (CCW) of ``conv(s0 B ∪ s_max B) ⊕ W`` with ``B = box(p, hx, hy)``,
    ``W = box(0, w)``, ``s0 = 1 / tau``: the velocity obstacle of a box over (0, tau] truncated
    at the speed scale ``s_max``, Minkowski-summed with the other's velocity set."""
    pts = []
    for s in (1.0 / tau, s_max):
        for sx in (-1, 1):
            for sy in (-1, 1):
                pts.append([s * p[0] + sx * (s * hx + w[0]), s * p[1] + sy * (s * hy + w[1])])
    P = np.array(pts)
    return convex_hull(P)


def convex_hull(P: np.ndarray) -> np.ndarray:
    P = np.unique(P, axis=0)
    if len(P) < 3:
        return P
    P = P[np.lexsort((P[:, 1], P[:, 0]))]

    def half(points: np.ndarray) -> list[np.ndarray]:
        h: list[np.ndarray] = []
        for q in points:
            while len(h) >= 2 and lp2d.cross(h[-1] - h[-2], q - h[-2]) <= 0:
                h.pop()
            h.append(q)
        return h

    lower = half(P)
    upper = half(P[::-1])
    return np.array(lower[:-1] + upper[:-1])


def polygon_edges(poly: np.ndarray) -> list[tuple[np.ndarray, np.ndarray, float, np.ndarray]]:
    """Each edge of a convex CCW polygon: (start, edge vector, length, outward unit normal)."""
    out = []
    for i in range(len(poly)):
        a = poly[i]
        e = poly[(i + 1) % len(poly)] - a
        L = float(np.hypot(e[0], e[1]))
        if L > 0:
            out.append((a, e, L, np.array([e[1], -e[0]]) / L))
    return out


def closest_on_edge(q: np.ndarray, a: np.ndarray, e: np.ndarray, L: float) -> tuple[np.ndarray, float]:
    t = min(max(float((q - a) @ e) / (L * L), 0.0), 1.0)
    c = a + t * e
    return c, float(np.hypot(*(q - c)))


def nearest_on_faces(poly: np.ndarray, q: np.ndarray, max_normal_x: float) -> tuple[np.ndarray, np.ndarray] | None:
    """Nearest point to ``q`` on the edges of a convex CCW polygon whose outward normal has
    ``n_x <= max_normal_x`` (the faces facing backward), and that normal; ``None`` if none."""
    best: tuple[float, np.ndarray, np.ndarray] | None = None
    for a, e, L, out in polygon_edges(poly):
        if out[0] > max_normal_x:
            continue
        c, d = closest_on_edge(q, a, e, L)
        if best is None or d < best[0]:
            best = (d, c, out)
    return None if best is None else (best[1], best[2])


def nearest_boundary(poly: np.ndarray, q: np.ndarray) -> tuple[np.ndarray, np.ndarray, bool]:
    """Nearest point of the boundary of a convex CCW polygon to ``q``, the outward normal
    there (pointing from the set toward outside), and whether ``q`` is inside."""
    best_d = math.inf
    best_p = poly[0]
    best_n = np.array([1.0, 0.0])
    inside = True
    for a, e, L, out in polygon_edges(poly):
        if float(out @ (q - a)) > 0:
            inside = False
        c, d = closest_on_edge(q, a, e, L)
        if d < best_d:
            best_d, best_p, best_n = d, c, out
    if not inside and best_d > 1e-12:
        best_n = (q - best_p) / best_d
    return best_p, best_n, inside


# ---------------------------------------------------------------------- kinematic ranges
def speed_range(c: OrcaDriveConfig, v: float) -> tuple[float, float]:
    """The speeds reachable in one period from ``v`` (the actuator box), within the speed range."""
    dv = c.actuators.accel_max_mps2 * c.period_s
    dvn = -c.actuators.accel_min_mps2 * c.period_s
    lo = max(c.speed_min_mps, v - dvn)
    hi = min(c.speed_max_mps, v + dv)
    return lo, max(hi, lo)


def heading_range(c: OrcaDriveConfig, psi: float, v: float) -> tuple[float, float]:
    """The headings reachable in one period from ``psi`` at speed ``v`` (the steering limit),
    within the heading bound; outside the bound, the one heading that steers back hardest."""
    beta_max = math.atan(0.5 * math.tan(c.actuators.steering_max_rad))
    dpsi = max(v, 0.0) * math.sin(beta_max) / (c.length_m / 2) * c.period_s
    lo = max(-c.heading_max_rad, psi - dpsi)
    hi = min(c.heading_max_rad, psi + dpsi)
    if lo > hi:  # heading outside the bound: steer back as hard as possible
        lo = hi = min(max(0.0, psi - dpsi), psi + dpsi)
    return lo, hi


def steering_for(c: OrcaDriveConfig, heading_des: float, psi: float, v: float) -> float:
    """The steering angle that turns the heading from ``psi`` to ``heading_des`` in one period
    at speed ``v`` (the bicycle's slip angle clipped to the steering limit); 0 below 0.5 m/s."""
    if v < 0.5:
        return 0.0
    beta_max = math.atan(0.5 * math.tan(c.actuators.steering_max_rad))
    yaw = (heading_des - psi) / c.period_s
    sb = float(np.clip(yaw * (c.length_m / 2) / v, -math.sin(beta_max), math.sin(beta_max)))
    beta = math.asin(sb)
    delta = math.atan(2.0 * math.tan(beta))
    return float(np.clip(delta, -c.actuators.steering_max_rad, c.actuators.steering_max_rad))


# ---------------------------------------------------------------------- the fallback
def fallback_velocity(
    c: OrcaDriveConfig,
    speeds: tuple[float, float],
    headings: tuple[float, float],
    current: np.ndarray,
    orca: list[lp2d.Line],
    road: list[lp2d.Line],
    stops: list[lp2d.Line] | None = None,
) -> np.ndarray:
    """Alg. 1 lines 13-18: sample ``V_A`` (a ``fallback_samples``-square grid of the speed
    range ``speeds`` x the heading range ``headings``); score ``W_orca * sum_i min(d_i, 1) -
    W_current * |v - current|`` over the ORCA lines, the road lines and the stopping lines kept
    hard (a sample that violates one is taken only if all do, the least-violating first; a
    stopping line bounds the speed, so that no sample meets it by turning)."""
    v_lo, v_hi = speeds
    h_lo, h_hi = headings
    sp = np.linspace(v_lo, v_hi, c.fallback_samples)
    hs = np.linspace(h_lo, h_hi, c.fallback_samples)
    V = (sp[:, None, None] * np.stack([np.cos(hs), np.sin(hs)], axis=-1)[None, :, :]).reshape(-1, 2)

    def dist(lines: list[lp2d.Line]) -> np.ndarray:
        if not lines:
            return np.zeros((V.shape[0], 0))
        P = np.array([ln.point for ln in lines])
        D = np.array([ln.direction for ln in lines])
        # signed distance into the permitted side: cross(d, v - p)
        return D[None, :, 0] * (V[:, None, 1] - P[None, :, 1]) - D[None, :, 1] * (V[:, None, 0] - P[None, :, 0])

    d_orca = dist(orca)
    d_road = dist(road)
    road_violation = np.maximum(-d_road, 0.0).sum(axis=1)
    if stops:
        # a stopping line v_x <= v_safe, hard, on the *speed*: a sample may not satisfy it by
        # turning (lowering v_x by heading sideways), only by slowing down
        v_safe = np.array([-ln.violation(np.zeros(2)) for ln in stops])
        road_violation = road_violation + np.maximum(np.hypot(V[:, 0], V[:, 1])[:, None] - v_safe[None, :], 0.0).sum(
            axis=1
        )
    score = c.w_orca * np.minimum(d_orca, 1.0).sum(axis=1) - c.w_current * np.hypot(*(V - current).T)
    score = score - 1e6 * road_violation
    return V[int(np.argmax(score))]
