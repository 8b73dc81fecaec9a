"""A certified backup for any lane (:class:`BrakeAlongLane`): full braking to a stop while
following a lane and its successor chain, and its set version whose commands contain the
concrete command of every state of a set.

The law (a function of the ego's state and the lanes' geometry only, :mod:`rta.lane_frame`):

- acceleration ``a = -min(brake, v / T)`` (:class:`rta.backup.BrakeInLane`'s: full braking, and
  in the last period exactly the deceleration that stops at its end);
- steering ``delta = clip(F(kappa) - k_psi(v) (e + B(kappa)) - k_r(v) r, +-delta_max)`` on the
  chosen lane, with ``r`` highway-env's lateral offset, ``e = wrap(psi - theta)`` the heading error to the lane's
  heading at the projection, ``kappa`` the lane's curvature at the look-ahead point ``u + tau v``
  (``tau = T / 2``: the middle of the period's travel; constant on an arc);
  ``F = atan(kappa L / sqrt(1 - (kappa L / 2)^2))``
  is the steering whose slip angle ``B = asin(kappa L / 2)`` makes highway-env's bicycle (rear
  axle ``L / 2`` behind the centre) move on a circle of curvature ``kappa`` at any speed; the
  heading error is taken to ``theta - B`` (the heading whose motion ``psi + beta`` is along the
  lane). The gains are scheduled on the distance ``D = T v + d0`` one period of the held steering
  covers: ``k_psi = c_psi L / D``, ``k_r = c_r L / D^2`` (a sampled-data design in space: with
  ``c_psi = 1.2``, ``c_r = 0.4`` the small-angle error map ``(r / D, e)`` over one period of
  length ``D`` has the eigenvalues 0 and 0.6), so a 1 s hold at 20 m/s does not overshoot.
- the chosen lane: the first of the chain whose progress (:mod:`rta.lane_frame`) is at most its
  length, else the last.

The set version (:meth:`BrakeAlongLane.input_set`) linearises the steering at the set's centre
with the set's generators (shared) and bounds the remainder by the mean-value form over the
set's interval hull ``B``: ``g(z) - g(c) - J (z - c) = (grad g(xi) - J)(z - c)``, ``xi`` in
``B``, with ``grad g`` enclosed by interval arithmetic on the closed forms
(:meth:`rta.lane_frame.ArcFrame.box`, :meth:`~rta.lane_frame.BaseFrame.box`): ``g_x = (F' - k_psi
B') kappa_x + k_psi theta_x - k_r r_x`` (and ``y``), ``g_psi = -k_psi``, ``g_v = (F' - k_psi B')
kappa_v - k_psi' (e + B) - k_r' r`` with ``k_psi' = -k_psi T / D``, ``k_r' = -2 k_r T / D``, every
factor's range over ``B``.
The heading error's wrap is one fixed whole turn over ``B`` when its range (``psi`` minus the
lane heading's) lies within ``(-pi, pi)`` about it; every lane the chain may pick over ``B`` is
bounded, each as ``J_ref (z - c)`` plus an interval (``J_ref`` the centre's lane). The clip is
enclosed by its chord over the steering range plus the interval of its gap (at the range's ends
and the limits). Where a piece cannot be bounded (a box holding an arc's centre, a heading
error of half a turn) the steering set is the whole actuator range. A relative margin covers
floating-point rounding.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from reach import CorrelatedInputSet, Zonotope
from reach.errors import InvalidInputError
from reach.interval_arith import iadd, imul, iscale
from rta.constants import POLICY_PERIOD_S, VEHICLE_LENGTH_M
from rta.controllers.base import ActuatorLimits
from rta.lane_frame import ArcFrame, BaseFrame, frame_of, ipow, wrap_angle
from rta.world import WorldState

__all__ = ["BrakeAlongLane", "brake_row"]

Ival = tuple[float, float]
_REL = 1e-9  # relative floating-point margin on every remainder
_ABS = 1e-12


def brake_row(c: np.ndarray, G: np.ndarray, brake: float, period_s: float) -> tuple[float, np.ndarray, float]:
    """``a = -min(brake, v / T)`` over the set ``(c, G)``: ``(centre, shared row, own radius)``
    (:class:`rta.backup.BrakeInLane`'s bound: linear under the knee, constant above it, else the
    chord of the concave ``min`` plus half its largest gap, at the knee), with a rounding margin."""
    p = G.shape[1]
    rv = float(np.abs(G[3]).sum())
    v_lo, v_hi = float(c[3]) - rv, float(c[3]) + rv
    knee = brake * period_s
    if v_hi <= knee:  # exact, but for rounding
        return -float(c[3]) / period_s, -G[3] / period_s, 1e-12 * (1.0 + abs(v_lo) + abs(v_hi)) / period_s
    if v_lo >= knee:
        return -brake, np.zeros(p), 0.0
    lam = (brake - v_lo / period_s) / (v_hi - v_lo)
    mu = v_lo / period_s - lam * v_lo
    dev = brake - (lam * knee + mu)
    dev = dev + 1e-12 * (1.0 + abs(dev) + brake)
    pad = 1e-12 * (1.0 + brake + (abs(v_lo) + abs(v_hi)) / period_s)
    return -(lam * float(c[3]) + mu) - 0.5 * dev, -lam * G[3], 0.5 * dev + pad


@dataclass(frozen=True, eq=False)
class BrakeAlongLane:
    """The lane-following backup (see the module docstring).

    Attributes:
        lanes: the chain, in driving order: highway-env lane objects or
            :class:`rta.road_network.NetworkLane` (its ``geometry`` is read), of class
            ``StraightLane``, ``SineLane`` or ``CircularLane``.
        brake_mps2, period_s, limits: the braking, the policy period ``T`` and the actuator box
            (``limits.steering_max_rad`` is the clip).
        c_psi, c_r, d0_m: the gains' constants (see the module docstring).
        length_m: the vehicle's length (highway-env's ``Vehicle.LENGTH``).
    """

    lanes: tuple[Any, ...]
    brake_mps2: float = 5.0
    period_s: float = POLICY_PERIOD_S
    limits: ActuatorLimits = field(default_factory=ActuatorLimits)
    c_psi: float = 1.2
    c_r: float = 0.4
    d0_m: float = 2.5
    length_m: float = VEHICLE_LENGTH_M

    name = "brake-along-lane"

    def __post_init__(self) -> None:
        if isinstance(self.lanes, (str, bytes)) or not isinstance(self.lanes, Sequence) or not self.lanes:
            raise InvalidInputError(f"BrakeAlongLane: expected a non-empty sequence of lanes, got {self.lanes!r}")
        geoms = tuple(getattr(ln, "geometry", ln) for ln in self.lanes)
        frames = tuple(frame_of(type(g).__name__, g, f"lane {i} of the chain") for i, g in enumerate(geoms))
        object.__setattr__(self, "lanes", tuple(self.lanes))
        object.__setattr__(self, "_geoms", geoms)
        object.__setattr__(self, "_frames", frames)
        for name in ("brake_mps2", "period_s", "length_m", "d0_m"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not 0.0 < v < math.inf:
                raise InvalidInputError(f"BrakeAlongLane: expected {name} a finite number > 0, got {v!r}")

    @classmethod
    def along(cls, road: Any, lane_id: Any, distance_m: float = 80.0, **kw: Any) -> BrakeAlongLane:
        """The chain from ``lane_id`` of a :class:`rta.road_network.NetworkRoad`, continued on
        each lane's first successor (the same index where there is one) until it is
        ``distance_m`` long or ends."""
        chain = [road.lane(lane_id)]
        total = chain[0].length_m
        while total < distance_m:
            nxt = road.successors(chain[-1].lane_id)
            if not nxt:
                break
            same = [j for j in nxt if j[2] == chain[-1].lane_id[2]]
            chain.append(road.lane(same[0] if same else nxt[0]))
            total += chain[-1].length_m
        return cls(tuple(chain), **kw)

    @property
    def tau_s(self) -> float:
        """The curvature's look-ahead time (half the period)."""
        return 0.5 * self.period_s

    # ------------------------------------------------------------------ the concrete law
    def lane_index(self, x: float, y: float) -> int:
        """The chain's lane the law follows at ``(x, y)``."""
        frames = self._frames  # type: ignore[attr-defined]
        for i, f in enumerate(frames[:-1]):
            if f.progress(x, y) <= f.length:
                return i
        return len(frames) - 1

    def gains(self, v: float) -> tuple[float, float]:
        """``(k_psi, k_r)`` at speed ``v``."""
        D = self.period_s * v + self.d0_m
        return self.c_psi * self.length_m / D, self.c_r * self.length_m / (D * D)

    def _law(self, k: float, e: float, r: float, v: float) -> float:
        h = 0.5 * k * self.length_m
        kp, kr = self.gains(v)
        return math.atan(k * self.length_m / math.sqrt(1.0 - h * h)) - kp * (e + math.asin(h)) - kr * r

    def steering_raw(self, x: float, y: float, psi: float, v: float) -> float:
        """The steering before the clip, by highway-env's own lane coordinates and heading."""
        i = self.lane_index(x, y)
        geom, frame = self._geoms[i], self._frames[i]  # type: ignore[attr-defined]
        s, r = geom.local_coordinates(np.array([x, y], dtype=float))
        e = wrap_angle(psi - float(geom.heading_at(s)))
        k = frame.curvature(x, y, v, self.tau_s)
        return self._law(k, e, float(r), v)

    def command(self, world: WorldState) -> tuple[float, float]:
        ego = world.ego
        return self.command_at(ego.x_m, ego.y_m, ego.heading_rad, ego.speed_mps)

    def command_at(self, x: float, y: float, psi: float, v: float) -> tuple[float, float]:
        a = -min(self.brake_mps2, v / self.period_s)
        m = self.limits.steering_max_rad
        return float(a), float(np.clip(self.steering_raw(x, y, psi, v), -m, m))

    # ------------------------------------------------------------------ the set version
    def _grad(self, fb: Any, e: Ival, v: Ival) -> list[Ival]:
        """Enclosures of ``(g_x, g_y, g_psi, g_v)`` from a frame box, the heading error's range
        and the speed range (see the module docstring)."""
        L, T = self.length_m, self.period_s
        D = (T * v[0] + self.d0_m, T * v[1] + self.d0_m)
        if D[0] <= 0.0:
            raise InvalidInputError(f"BrakeAlongLane: a speed range {v!r} below -d0 / T")
        invD = (1.0 / D[1], 1.0 / D[0])
        kp = iscale(self.c_psi * L, invD)
        kr = iscale(self.c_r * L, imul(invD, invD))
        kp_v = iscale(-T, imul(kp, invD))
        kr_v = iscale(-2.0 * T, imul(kr, invD))
        kappa = fb.kappa
        hmin = 0.0 if kappa[0] <= 0.0 <= kappa[1] else min(abs(kappa[0]), abs(kappa[1])) * 0.5 * L
        hmax = max(abs(kappa[0]), abs(kappa[1])) * 0.5 * L
        if hmax >= 1.0:
            raise InvalidInputError(f"BrakeAlongLane: a lane curvature {kappa!r} beyond the vehicle's turning")
        # F' = (L/2) 2 / (sqrt(1 - h^2) (1 + 3 h^2)), B' = (L/2) / sqrt(1 - h^2), h = kappa L / 2
        a1 = ipow((1.0 - hmax * hmax, 1.0 - hmin * hmin), -0.5)
        a2 = (2.0 / (1.0 + 3.0 * hmax * hmax), 2.0 / (1.0 + 3.0 * hmin * hmin))
        dphi = iscale(0.5 * L, imul(a1, iadd(a2, iscale(-1.0, kp))))
        b = (math.asin(0.5 * L * kappa[0]), math.asin(0.5 * L * kappa[1]))
        gx = iadd(imul(dphi, fb.k_x), imul(kp, fb.th_x), iscale(-1.0, imul(kr, fb.r_x)))
        gy = iadd(imul(dphi, fb.k_y), imul(kp, fb.th_y), iscale(-1.0, imul(kr, fb.r_y)))
        gv = iadd(imul(dphi, fb.k_v), iscale(-1.0, imul(kp_v, iadd(e, b))), iscale(-1.0, imul(kr_v, fb.r)))
        return [gx, gy, iscale(-1.0, kp), gv]

    def _piece(self, frame: ArcFrame | BaseFrame, c: np.ndarray, lo: np.ndarray, hi: np.ndarray,
               rad: np.ndarray) -> tuple[float, np.ndarray, Ival] | None:
        """On one lane: ``(g(c), J, remainder interval)`` with ``g(z) - g(c) - J (z - c)`` in the
        interval for every ``z`` of the box; ``None`` where it cannot be bounded."""
        tau = self.tau_s
        v_box = (float(lo[3]), float(hi[3]))
        vc = float(c[3])
        if self.period_s * v_box[0] + self.d0_m <= 0.5 * self.d0_m:
            return None
        fb = frame.box(lo, hi, v_box, tau)
        fc = frame.box(c, c, (vc, vc), tau)
        if fb is None or fc is None:
            return None
        # the heading error's wrap: one whole turn n over the box
        r_c, th_c = frame.point(float(c[0]), float(c[1]))
        n = round((float(c[2]) - th_c) / (2.0 * math.pi))
        e_box = (float(lo[2]) - fb.theta[1] - 2.0 * math.pi * n, float(hi[2]) - fb.theta[0] - 2.0 * math.pi * n)
        if not (-math.pi + 1e-6 < e_box[0] and e_box[1] < math.pi - 1e-6):
            return None
        e_c = float(c[2]) - th_c - 2.0 * math.pi * n
        k_c = frame.curvature(float(c[0]), float(c[1]), vc, tau)
        g_c = self._law(k_c, e_c, r_c, vc)
        J = np.array([0.5 * (g[0] + g[1]) for g in self._grad(fc, (e_c, e_c), (vc, vc))])
        rem = (0.0, 0.0)
        for gi, Ji, ri in zip(self._grad(fb, e_box, v_box), J, rad):
            rem = iadd(rem, imul((gi[0] - Ji, gi[1] - Ji), (-float(ri), float(ri))))
        return g_c, J, rem

    def _candidates(self, lo: np.ndarray, hi: np.ndarray) -> list[int] | None:
        """Every lane of the chain the law may pick over the box (``None``: cannot tell)."""
        out = []
        frames = self._frames  # type: ignore[attr-defined]
        for i, f in enumerate(frames):
            fb = f.box(lo, hi, (float(lo[3]), float(hi[3])), self.tau_s)
            if fb is None:
                return None
            last = i == len(frames) - 1
            if last or fb.progress[0] <= f.length:
                out.append(i)
            if last or fb.progress[1] <= f.length:  # it cannot be past this lane's end
                break
        return out

    def steering_set(self, S: Zonotope) -> tuple[float, np.ndarray, float]:
        """The steering over ``S``: ``(centre, shared row, own radius)`` before the clip is
        applied, as :meth:`input_set` uses it (an own radius of ``inf``: cannot be bounded)."""
        c, G = np.asarray(S.center, float), np.asarray(S.generators, float)
        rad = np.abs(G).sum(axis=1)
        lo, hi = c - rad, c + rad
        cands = self._candidates(lo, hi)
        ref = self.lane_index(float(c[0]), float(c[1]))
        pieces = None if cands is None else [self._piece(self._frames[i], c, lo, hi, rad)  # type: ignore[attr-defined]
                                             for i in cands]
        if pieces is None or any(p is None for p in pieces):
            return 0.0, np.zeros(G.shape[1]), math.inf
        by = dict(zip(cands, pieces))
        ref_piece = by.get(ref, pieces[0])
        J_ref = ref_piece[1]
        o_lo, o_hi = math.inf, -math.inf
        for g_c, J, rem in pieces:  # type: ignore[misc]
            spread = float(np.abs(J - J_ref) @ rad)
            o_lo = min(o_lo, g_c + rem[0] - spread)
            o_hi = max(o_hi, g_c + rem[1] + spread)
        scale = abs(o_lo) + abs(o_hi) + float(np.abs(J_ref) @ rad) + 1.0
        o_lo, o_hi = o_lo - _REL * scale - _ABS, o_hi + _REL * scale + _ABS
        return 0.5 * (o_lo + o_hi), J_ref @ G, 0.5 * (o_hi - o_lo)

    def input_set(self, S: Zonotope) -> CorrelatedInputSet:
        """The backup's commands over the state set ``S`` (sound, see the module docstring)."""
        c, G = np.asarray(S.center, float), np.asarray(S.generators, float)
        p = G.shape[1]
        a_c, a_row, a_own = brake_row(c, G, self.brake_mps2, self.period_s)
        u0, u_row, u_own = self.steering_set(S)
        m = self.limits.steering_max_rad
        if not math.isfinite(u_own):
            d_c, d_row, d_own = 0.0, np.zeros(p), m
        else:
            d_c, d_row, d_own = _clip_relaxed(u0, u_row, u_own, m)
        cu = np.array([a_c, d_c])
        Gu = np.zeros((2, p + 2))
        Gu[0, :p], Gu[0, p] = a_row, a_own
        Gu[1, :p], Gu[1, p + 1] = d_row, d_own
        keep = np.concatenate([np.ones(p, bool), np.abs(Gu[:, p:]).sum(axis=0) > 0.0])
        return CorrelatedInputSet(Zonotope(cu, Gu[:, keep]), shared=p)


def _clip_relaxed(u0: float, row: np.ndarray, own: float, m: float) -> tuple[float, np.ndarray, float]:
    """``clip(u, -m, m)`` over ``u = u0 + row . alpha + own beta``: ``(centre, row, own)``.

    Inside the limits: ``u`` itself; beyond one: the constant; straddling: the chord
    ``lam u`` of the clip over the range ``[l, h]`` plus the interval of ``clip(u) - lam u``, which
    is piecewise linear, so its extremes are at ``l``, ``h`` and the limits inside."""
    half = float(np.abs(row).sum()) + own
    l, h = u0 - half, u0 + half
    if -m <= l and h <= m:
        return u0, row, own
    if h <= -m or l >= m:
        return (-m if h <= -m else m), np.zeros_like(row), 0.0
    f_l, f_h = min(max(l, -m), m), min(max(h, -m), m)
    lam = (f_h - f_l) / (h - l)
    pts = [l, h] + [b for b in (-m, m) if l < b < h]
    off = [min(max(t, -m), m) - lam * t for t in pts]
    o_lo, o_hi = min(off), max(off)
    pad = 1e-12 * (1.0 + abs(o_lo) + abs(o_hi) + abs(lam * u0))
    o_lo, o_hi = o_lo - pad, o_hi + pad
    return lam * u0 + 0.5 * (o_lo + o_hi), lam * row, lam * own + 0.5 * (o_hi - o_lo)
