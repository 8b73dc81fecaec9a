"""One sub-step of highway-env's bicycle on a zonotope: the linearisation and its remainders.

The state is augmented with the held input, ``z = (x, y, psi, v, a, beta)``
(:func:`_augment`); :func:`_euler_substep` (``Vehicle.step``, with the speed saturation of
``clip_actions``, :func:`_saturation`) and :func:`_continuous_substep` (the ODE by the
midpoint rule plus its quadrature error) map ``(c, G)`` to the next zonotope, linearised at
the centre with the Lagrange remainder bounded by interval arithmetic on the closed-form second
derivatives over the set's hull, and return the chord data that encloses the motion between
the two sub-steps (:func:`_chord_set`). The method and its references are in
:mod:`reach.solve.bicycle_reach`.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from reach.bicycle.params import BicycleParams
from reach.interval_arith import iabs_max, iadd, icos, imul, iscale, isin
from reach.sets.zonotope import Zonotope
from reach.solve import kernels as _kernels

X, Y, PSI, V, A, B = range(6)
_BETA_DD_MAX = 2.2  # max |d^2/d delta^2 arctan(tan(delta)/2)| on (-pi/2, pi/2) is 2.131
_REL_MARGIN = 1e-9
_ABS_MARGIN = 1e-12
# Scale of the Lagrange remainder. 1.0 is the sound method; the test-suite's canary (and the
# mutation check) set it to 0.0 to show that the soundness tests catch its absence.
_REMAINDER_SCALE = 1.0


def _beta(delta: float) -> float:
    return math.atan(0.5 * math.tan(delta))


def _beta_affine(lo: float, hi: float, smax: float) -> tuple[float, float, float]:
    """``(m, e_lo, e_hi)`` with ``beta(sat(d)) in m d + [e_lo, e_hi]`` for all d in [lo, hi].

    Sound. Inside the actuator range the secant slope is used; the error ``beta(d) - m d``
    has its extrema at the ends or where ``beta'(d) = 2 / (1 + 3 cos^2 d) = m`` (closed
    form). Where [lo, hi] leaves the range the slope is 0 (the interval of beta).
    """
    if lo < -smax or hi > smax:
        b_lo = _beta(min(max(lo, -smax), smax))
        b_hi = _beta(min(max(hi, -smax), smax))
        pad = _ABS_MARGIN + _REL_MARGIN * max(abs(b_lo), abs(b_hi))
        return 0.0, b_lo - pad, b_hi + pad
    width = hi - lo
    if width <= 1e-7:
        mid = 0.5 * (lo + hi)
        m = 2.0 / (1.0 + 3.0 * math.cos(mid) ** 2)
        e0 = _beta(mid) - m * mid
        pad = _BETA_DD_MAX * width * width / 8.0 + _ABS_MARGIN + _REL_MARGIN * abs(e0)
        # |beta(d) - [beta(mid) + m (d - mid)]| <= M (d - mid)^2 / 2 <= M width^2 / 8
        return m, e0 - pad, e0 + pad
    m = (_beta(hi) - _beta(lo)) / width
    cands = [lo, hi]
    q = (2.0 / m - 1.0) / 3.0
    if 0.0 <= q <= 1.0:
        d0 = math.acos(math.sqrt(q))
        cands += [d for d in (d0, -d0) if lo < d < hi]
    errs = [_beta(d) - m * d for d in cands]
    pad = _ABS_MARGIN + _REL_MARGIN * max(abs(e) for e in errs)
    return m, min(errs) - pad, max(errs) + pad


# ---------------------------------------------------------------------------------------
# input handling


def _augment(
    c4: np.ndarray, G4: np.ndarray, u: Zonotope, shared: int, params: BicycleParams
) -> tuple[np.ndarray, np.ndarray]:
    """The 6-D set (state, accel, beta) at a period start."""
    p = G4.shape[1]
    Gu = u.generators
    own = Gu[:, shared:]
    q = own.shape[1]
    c = np.empty(6)
    c[:4] = c4
    G = np.zeros((6, p + q + 1))
    G[:4, :p] = G4
    c[A] = u.center[0]
    c[B] = u.center[1]
    if shared:
        G[A, :p] = Gu[0, :shared]
        G[B, :p] = Gu[1, :shared]
    G[A, p : p + q] = own[0]
    G[B, p : p + q] = own[1]
    rd = float(np.abs(G[B]).sum())
    m, e_lo, e_hi = _beta_affine(c[B] - rd, c[B] + rd, params.steering_max_rad)
    c[B] = m * c[B] + 0.5 * (e_lo + e_hi)
    G[B] *= m
    G[B, -1] = 0.5 * (e_hi - e_lo)
    G = G[:, np.any(G != 0.0, axis=0)]
    return c, G


def _neg_half_q(ival: tuple[float, float], q: float) -> tuple[float, float]:
    """Range of ``-0.5 * w * s`` for ``w`` in ``ival`` and ``s`` in ``[0, q]``."""
    return (-0.5 * q * max(ival[1], 0.0), -0.5 * q * min(ival[0], 0.0))


# ---------------------------------------------------------------------------------------
# one Euler sub-step of Vehicle.step


def _saturation(
    c: np.ndarray,
    G: np.ndarray,
    cn: np.ndarray,
    Gn: np.ndarray,
    r: np.ndarray,
    dt: float,
    params: BicycleParams,
) -> tuple[float, float]:
    """Apply ``clip_actions`` to rows A and V of (cn, Gn) in place.

    highway-env's ``clip_actions`` overwrites the stored acceleration, so the clipped value
    ``a' = a - s`` persists over the remaining sub-steps of the period; the speed gains
    ``dt a'``. Row A therefore receives the correction ``-s`` and row V ``-dt s`` (the same
    factor). Returns ``(mid, rad)``: an extra correction ``mid +- rad`` of the acceleration
    (to be added, times ``dt`` for the speed, as one new generator), ``(0, 0)`` if none.
    """
    vmin, vmax = params.min_speed_mps, params.max_speed_mps
    v_lo, v_hi = c[V] - r[V], c[V] + r[V]
    a_lo, a_hi = c[A] - r[A], c[A] + r[A]
    if v_lo >= vmin and v_hi <= vmax:
        return 0.0, 0.0
    p0 = G.shape[1]
    if v_lo > vmax or v_hi < vmin:
        # the whole set beyond one limit: a' = a -/+ relu(z), z linear in the factors
        if v_lo > vmax:
            zc, zg, sign = c[A] + c[V] - vmax, G[A] + G[V], -1.0
        else:
            zc, zg, sign = vmin - c[V] - c[A], -(G[A] + G[V]), 1.0
        zr = float(np.abs(zg).sum())
        zl, zu = zc - zr, zc + zr
        if zu <= 0.0:
            return 0.0, 0.0
        if zl >= 0.0:
            lam, mu = 1.0, 0.0
        else:
            lam = zu / (zu - zl)
            mu = -lam * zl / 2.0  # DeepZ: relu(z) in lam z + mu +- mu
        for row, k in ((A, 1.0), (V, dt)):
            cn[row] += sign * k * (lam * zc + mu)
            Gn[row, :p0] += sign * k * lam * zg
        return 0.0, mu
    # straddling a limit: both branches (s = 0 within the limits, s = relu(z) beyond)
    if v_hi > vmax and v_lo >= vmin:
        zc, zg = c[A] + c[V] - vmax, G[A] + G[V]
        zb = _max_linear_given(zc, zg, -G[V], c[V] - vmax)
        return _straddle(cn, Gn, p0, zc, zg, min(zb, a_hi + v_hi - vmax), -1.0, dt)
    if v_lo < vmin and v_hi <= vmax:
        zc, zg = vmin - c[V] - c[A], -(G[A] + G[V])
        zb = _max_linear_given(zc, zg, G[V], vmin - c[V])
        return _straddle(cn, Gn, p0, zc, zg, min(zb, vmin - v_lo - a_lo), 1.0, dt)
    # straddling both limits (a speed set wider than the speed range): the largest s of each
    # side as an independent term — the largest z over the states beyond that limit, a linear
    # program over the factors with one constraint, solved exactly
    lo = 0.0
    hi = 0.0
    if v_hi > vmax:
        zmax = _max_linear_given(c[A] + c[V] - vmax, G[A] + G[V], -G[V], c[V] - vmax)
        lo = -max(0.0, min(zmax, a_hi + v_hi - vmax))
    if v_lo < vmin:
        zmax = _max_linear_given(vmin - c[V] - c[A], -(G[A] + G[V]), G[V], vmin - c[V])
        hi = max(0.0, min(zmax, vmin - v_lo - a_lo))
    return 0.5 * (lo + hi), 0.5 * (hi - lo)


def _straddle(cn: np.ndarray, Gn: np.ndarray, p0: int, zc: float, zg: np.ndarray, zb: float,
              sign: float, dt: float) -> tuple[float, float]:
    """The clip's correction ``a' = a + sign * s`` for a speed set straddling one limit, in a
    form that keeps its dependence on the state (rows A and V of ``(cn, Gn)`` in place).

    For every state of the set ``0 <= s <= min(U, zb)``: ``s = 0`` within the limit and
    ``s = relu(z)`` beyond it, where ``z = zc + zg·e`` (linear in the factors ``e``), ``U`` is
    the upper line of ``relu(z)`` over the set's range of ``z`` (DeepZ) and ``zb`` the largest
    ``z`` over the states beyond the limit. Then for any ``k`` in [0, 1]
    ``s - k U`` lies in ``[-k Umax, (1 - k) W]``, ``W = min(Umax, zb)``, so
    ``s = k U + m +- rho`` with ``m = ((1 - k) W - k Umax) / 2`` and
    ``rho = ((1 - k) W + k Umax) / 2``. ``k = 0`` is an independent term of width ``W`` (which
    lets the stored acceleration's range grow by ``W`` every sub-step a set straddles the limit);
    ``k = 1`` is the beyond-branch's value ``relu(z)`` exactly plus a one-sided term; ``k`` is
    chosen to minimise the radii of rows A and V (convex, piecewise linear in ``k``: its
    breakpoints are tried). Returns ``(0, rho)``: the independent term for the caller."""
    zr = float(np.abs(zg).sum())
    zl, zu = zc - zr, zc + zr
    if zu <= 0.0 or zb <= 0.0:
        return 0.0, 0.0
    if zl >= 0.0:
        uc, ug = zc, zg
    else:
        lam = zu / (zu - zl)
        uc, ug = lam * (zc - zl), lam * zg
    umax = uc + float(np.abs(ug).sum())
    w = min(umax, zb)
    ga, gv = Gn[A, :p0], Gn[V, :p0]
    # the correction enters a' = a + sign * s and v' = v + sign * dt * s (rows A and V)
    cands = {0.0, 1.0}
    nz = ug != 0.0
    for row in (ga, gv / dt):
        q = -sign * row[nz] / ug[nz]
        cands.update(float(x) for x in q if 0.0 < x < 1.0)
    best = None
    for k in sorted(cands):
        rho = 0.5 * ((1.0 - k) * w + k * umax)
        cost = float(np.abs(ga + sign * k * ug).sum()) + float(np.abs(gv / dt + sign * k * ug).sum()) + 2.0 * rho
        if best is None or cost < best[0] - 1e-15:
            best = (cost, k, rho)
    _, k, rho = best
    m = 0.5 * ((1.0 - k) * w - k * umax)
    rho = rho + 1e-12 * (1.0 + abs(m) + umax)
    for row, f in ((A, 1.0), (V, dt)):
        cn[row] += sign * f * (k * uc + m)
        Gn[row, :p0] += sign * f * k * ug
    return 0.0, rho


def _max_linear_given(fc: float, f: np.ndarray, g: np.ndarray, h: float) -> float:
    """``max fc + f·e`` over ``e in [-1, 1]^p`` with ``g·e <= h`` (exact: a fractional
    knapsack); ``-inf`` if no ``e`` satisfies the constraint. Rounding is covered by a
    relative margin, as everywhere in the remainder terms."""
    e = np.where(f > 0, 1.0, np.where(f < 0, -1.0, -np.sign(g)))
    excess = float(g @ e) - h
    val = fc + float(np.abs(f).sum())
    if excess <= 0.0:
        return val + 1e-12 * (1.0 + abs(val))
    # reduce g·e by `excess`: moving e_i toward -sign(g_i) frees up to |g_i| |e_i + sign(g_i)|
    # of the constraint at a cost |f_i| / |g_i| per unit
    avail = np.abs(g) * np.abs(e + np.sign(g))
    idx = np.flatnonzero(avail > 0)
    if float(avail[idx].sum()) < excess * (1.0 - 1e-12):
        return -math.inf
    cost = np.abs(f[idx]) / np.abs(g[idx])
    for j in np.argsort(cost, kind="stable"):
        take = min(float(avail[idx[j]]), excess)
        val -= take * float(cost[j])
        excess -= take
        if excess <= 0.0:
            break
    return val + 1e-9 * (1.0 + abs(val) + float(np.abs(f).sum()))


def _add_remainders(cn: np.ndarray, Gn: np.ndarray, p0: int, rx: tuple[float, float], ry: tuple[float, float],
                    rpsi: tuple[float, float]) -> None:
    """Add the remainder intervals of rows X, Y, PSI (scaled by ``_REMAINDER_SCALE``) as the
    axis-aligned columns ``p0 + row``, and the rounding margin on every state row, in place."""
    if _REMAINDER_SCALE != 1.0:
        rx, ry, rpsi = ((_REMAINDER_SCALE * lo, _REMAINDER_SCALE * hi) for lo, hi in (rx, ry, rpsi))
    for row, (lo, hi) in ((X, rx), (Y, ry), (PSI, rpsi)):
        cn[row] += 0.5 * (lo + hi)
        Gn[row, p0 + row] = 0.5 * (hi - lo)
    rn = np.abs(Gn).sum(axis=1)
    for row in (X, Y, PSI, V):
        Gn[row, p0 + row] += _ABS_MARGIN + _REL_MARGIN * 1e-3 * (abs(cn[row]) + rn[row])


def _euler_substep(
    c: np.ndarray, G: np.ndarray, dt: float, params: BicycleParams
) -> tuple[np.ndarray, np.ndarray, tuple[Any, ...]]:
    """One ``Vehicle.step(dt)`` on the zonotope (c, G); returns ``(c', G', chord)``, where
    ``_chord_set(chord)`` encloses the segments between every state and its successor.

    Runs the compiled kernel (:mod:`reach.solve.kernels`, equal to the last bit to
    :func:`_euler_substep_reference`) while it is on and the arrays are contiguous float64 (C or Fortran order),
    else the reference (``SIMPLEX_DRIVE_COMPILED=0`` forces it)."""
    k = _kernels.euler_substep
    if (
        k is not None
        and type(c) is np.ndarray
        and type(G) is np.ndarray
        and c.dtype == np.float64
        and G.dtype == np.float64
        and c.shape == (6,)
        and G.ndim == 2
        and G.shape[0] == 6
        and c.flags.c_contiguous
        and (G.flags.c_contiguous or G.flags.f_contiguous)
    ):
        ok, cn, Gfull, Gn = k(c, G, float(dt), float(params.lr_m), float(params.min_speed_mps),
                              float(params.max_speed_mps), _REL_MARGIN, _ABS_MARGIN, float(_REMAINDER_SCALE),
                              not G.flags.c_contiguous)
        if ok:
            return cn, Gn, (c, G, cn, Gfull, None)
    return _euler_substep_reference(c, G, dt, params)


def _euler_substep_reference(
    c: np.ndarray, G: np.ndarray, dt: float, params: BicycleParams
) -> tuple[np.ndarray, np.ndarray, tuple[Any, ...]]:
    """The Python reference of :func:`_euler_substep` (the compiled kernel is tested equal to it)."""
    lr = params.lr_m
    x, y, psi, v, a, b = c
    th = psi + b
    cth, sth = math.cos(th), math.sin(th)
    sb, cb = math.sin(b), math.cos(b)
    absG = np.abs(G)
    r = absG.sum(axis=1)
    gth = G[PSI] + G[B]
    rth = float(np.abs(gth).sum())
    rv, rb = float(r[V]), float(r[B])

    cn = c.copy()
    cn[X] = x + dt * v * cth
    cn[Y] = y + dt * v * sth
    cn[PSI] = psi + dt * v * sb / lr
    cn[V] = v + dt * a
    p0 = G.shape[1]
    Gn = np.empty((6, p0 + 5))
    Gn[:, :p0] = G
    Gn[:, p0:] = 0.0
    Gn[X, :p0] += dt * (-v * sth * gth + cth * G[V])
    Gn[Y, :p0] += dt * (v * cth * gth + sth * G[V])
    Gn[PSI, :p0] += (dt / lr) * (sb * G[V] + v * cb * G[B])
    Gn[V, :p0] += dt * G[A]

    # Lagrange remainders (Hessians of v cos(th), v sin(th) in (v, th); v sin(b) in (v, b))
    th_i = (th - rth, th + rth)
    v_i = (v - rv, v + rv)
    b_i = (b - rb, b + rb)
    s_i, c_i = isin(th_i), icos(th_i)
    P, Q = rv * rth, rth * rth
    t1 = iabs_max(s_i) * P
    t2 = _neg_half_q(imul(v_i, c_i), Q)
    rx = (dt * (t2[0] - t1), dt * (t2[1] + t1))
    t1 = iabs_max(c_i) * P
    t2 = _neg_half_q(imul(v_i, s_i), Q)
    ry = (dt * (t2[0] - t1), dt * (t2[1] + t1))
    # A second enclosure of the same remainders: the quadratic term with the Hessian at the
    # centre, plus the third-order Lagrange remainder over the box
    # (d3 v cos th: d_v th th = -cos th, d_th^3 = v sin th; d3 v sin th: -sin th, -v cos th).
    # Both contain the remainder, so their intersection does.
    R3 = rth * Q
    cub_x = 0.5 * iabs_max(c_i) * rv * Q + iabs_max(imul(v_i, s_i)) * R3 / 6.0
    qx = _neg_half_q((v * cth, v * cth), Q)
    rx2 = (dt * (qx[0] - abs(sth) * P - cub_x), dt * (qx[1] + abs(sth) * P + cub_x))
    cub_y = 0.5 * iabs_max(s_i) * rv * Q + iabs_max(imul(v_i, c_i)) * R3 / 6.0
    qy = _neg_half_q((v * sth, v * sth), Q)
    ry2 = (dt * (qy[0] - abs(cth) * P - cub_y), dt * (qy[1] + abs(cth) * P + cub_y))
    rx = (max(rx[0], rx2[0]), min(rx[1], rx2[1]))
    ry = (max(ry[0], ry2[0]), min(ry[1], ry2[1]))
    t1 = iabs_max(icos(b_i)) * rv * rb
    t2 = _neg_half_q(imul(v_i, isin(b_i)), rb * rb)
    k = dt / lr
    rpsi = (k * (t2[0] - t1), k * (t2[1] + t1))
    sat_mid, sat_rad = _saturation(c, G, cn, Gn, r, dt, params)
    if sat_mid != 0.0 or sat_rad != 0.0:
        cn[A] += sat_mid
        cn[V] += dt * sat_mid
        Gn[A, p0 + 4] = sat_rad
        Gn[V, p0 + 4] = dt * sat_rad
    _add_remainders(cn, Gn, p0, rx, ry, rpsi)
    chord = (c, G, cn, Gn, None)  # the interval set, built only if asked for (_chord_set)
    Gn = Gn[:, np.any(Gn != 0.0, axis=0)]
    return cn, Gn, chord


def _chord_set(chord: tuple[Any, ...]) -> tuple[np.ndarray, np.ndarray]:
    """The interval set of one sub-step: every point between a state and its successor (same
    factors: ``z + tau (F(z) - z)``, ``tau`` in [0, 1], enclosed as CORA's ``enclose`` does),
    plus, for the ODE, the curve's deviation from its chord. Sound."""
    c, G, cn, Gn, dev = chord
    p0 = G.shape[1]
    parts = [0.5 * (G + Gn[:, :p0]), 0.5 * (Gn[:, :p0] - G), 0.5 * (cn - c)[:, None], Gn[:, p0:]]
    if dev is not None:
        parts.append(dev)
    return 0.5 * (c + cn), np.hstack(parts)


# ---------------------------------------------------------------------------------------
# one sub-step of the continuous ODE (midpoint quadrature + rigorous error)


def _ihull(c: np.ndarray, r: np.ndarray, i: int) -> tuple[float, float]:
    return (float(c[i] - r[i]), float(c[i] + r[i]))


def _quadratic_form_bound(
    H: list[list[tuple[float, float]]], rad: Sequence[float]
) -> tuple[float, float]:
    """Range of ``1/2 dz^T H dz`` for ``|dz_j| <= rad_j`` and ``H_jk`` in interval ``H[j][k]``."""
    lo = hi = 0.0
    n = len(rad)
    for j in range(n):
        for kk in range(n):
            h = H[j][kk]
            if j == kk:
                t = imul(h, (0.0, rad[j] * rad[j]))
            else:
                w = rad[j] * rad[kk]
                t = imul(h, (-w, w))
            lo += t[0]
            hi += t[1]
    return 0.5 * lo, 0.5 * hi


def _continuous_substep(
    c: np.ndarray, G: np.ndarray, h: float, params: BicycleParams
) -> tuple[np.ndarray, np.ndarray, tuple[Any, ...]]:
    lr = params.lr_m
    x, y, psi, v, a, b = c
    sb, cb = math.sin(b), math.cos(b)
    kk = sb / lr
    w = v * h / 2 + a * h * h / 8
    Wf = v * h + a * h * h / 2
    thm = psi + b + kk * w
    vm = v + a * h / 2
    cth, sth = math.cos(thm), math.sin(thm)
    # gradients over (psi, v, a, beta) at the center
    gth = np.array([1.0, kk * h / 2, kk * h * h / 8, 1.0 + cb / lr * w])
    gu = np.array([0.0, 1.0, h / 2, 0.0])
    cn = c.copy()
    cn[X] = x + h * vm * cth
    cn[Y] = y + h * vm * sth
    cn[PSI] = psi + kk * Wf
    cn[V] = v + a * h
    p0 = G.shape[1]
    Gs = G[[PSI, V, A, B], :]
    Gn = np.zeros((6, p0 + 4))
    Gn[:, :p0] = G
    Gn[X, :p0] += h * ((cth * gu - vm * sth * gth) @ Gs)
    Gn[Y, :p0] += h * ((sth * gu + vm * cth * gth) @ Gs)
    gpsi = np.array([0.0, kk * h, kk * h * h / 2, cb / lr * Wf])
    Gn[PSI, :p0] += gpsi @ Gs
    Gn[V, :p0] += h * G[A]

    r = np.abs(G).sum(axis=1)
    psi_i, v_i, a_i, b_i = (_ihull(c, r, i) for i in (PSI, V, A, B))
    sb_i, cb_i = isin(b_i), icos(b_i)
    k_i = iscale(1 / lr, sb_i)
    kc_i = iscale(1 / lr, cb_i)
    w_i = iadd(iscale(h / 2, v_i), iscale(h * h / 8, a_i))
    W_i = iadd(iscale(h, v_i), iscale(h * h / 2, a_i))
    th_i = iadd(psi_i, b_i, imul(k_i, w_i))
    u_i = iadd(v_i, iscale(h / 2, a_i))
    z0 = (0.0, 0.0)
    one = (1.0, 1.0)
    dth = [one, iscale(h / 2, k_i), iscale(h * h / 8, k_i), iadd(one, imul(kc_i, w_i))]
    du = [z0, one, (h / 2, h / 2), z0]
    d2th = [[z0] * 4 for _ in range(4)]
    d2th[1][3] = d2th[3][1] = iscale(h / 2, kc_i)
    d2th[2][3] = d2th[3][2] = iscale(h * h / 8, kc_i)
    d2th[3][3] = imul(iscale(-1.0, k_i), w_i)
    s_i, c_i = isin(th_i), icos(th_i)
    us_i, uc_i = imul(u_i, s_i), imul(u_i, c_i)

    def hess(
        trig_a: tuple[float, float], uc: tuple[float, float], us: tuple[float, float], sign: float
    ) -> list[list[tuple[float, float]]]:
        # x: d2 (u cos th) = -sin th (du dth^T + dth du^T) - u cos th dth dth^T - u sin th d2th
        # y: d2 (u sin th) = cos th (du dth^T + dth du^T) - u sin th dth dth^T + u cos th d2th
        Hm = [[z0] * 4 for _ in range(4)]
        for j in range(4):
            for q in range(4):
                cross = iadd(imul(du[j], dth[q]), imul(dth[j], du[q]))
                t = iadd(
                    imul(trig_a, cross),
                    imul(iscale(-1.0, uc), imul(dth[j], dth[q])),
                    imul(iscale(sign, us), d2th[j][q]),
                )
                Hm[j][q] = iscale(h, t)
        return Hm

    rad = [float(r[i]) for i in (PSI, V, A, B)]
    rx = _quadratic_form_bound(hess(iscale(-1.0, s_i), uc_i, us_i, -1.0), rad)
    ry = _quadratic_form_bound(hess(c_i, us_i, uc_i, 1.0), rad)
    Hp = [[z0] * 4 for _ in range(4)]
    Hp[1][3] = Hp[3][1] = iscale(h, kc_i)
    Hp[2][3] = Hp[3][2] = iscale(h * h / 2, kc_i)
    Hp[3][3] = imul(iscale(-1.0, k_i), W_i)
    rpsi = _quadratic_form_bound(Hp, rad)

    # midpoint-rule error h^3/24 g''(xi) over the step's a-priori enclosure
    vs_i = iadd(v_i, imul(a_i, (0.0, h)))
    ths_i = iadd(psi_i, b_i, imul(k_i, iadd(imul(v_i, (0.0, h)), imul(a_i, (0.0, h * h / 2)))))
    ss_i, cs_i = isin(ths_i), icos(ths_i)
    akv = imul(imul(a_i, k_i), vs_i)
    k2v3 = imul(imul(k_i, k_i), imul(vs_i, imul(vs_i, vs_i)))
    gx = iadd(iscale(-3.0, imul(akv, ss_i)), iscale(-1.0, imul(k2v3, cs_i)))
    gy = iadd(iscale(3.0, imul(akv, cs_i)), iscale(-1.0, imul(k2v3, ss_i)))
    q3 = h**3 / 24
    rx = iadd(rx, iscale(q3, gx))
    ry = iadd(ry, iscale(q3, gy))

    _add_remainders(cn, Gn, p0, rx, ry, rpsi)

    # the curve's deviation from its chord over [0, h]: h^2/8 sup |z''|
    kv2 = imul(k_i, imul(vs_i, vs_i))
    xdd = iadd(imul(a_i, cs_i), iscale(-1.0, imul(kv2, ss_i)))
    ydd = iadd(imul(a_i, ss_i), imul(kv2, cs_i))
    pdd = imul(k_i, a_i)
    dev = np.zeros(6)
    dev[X] = h * h / 8 * iabs_max(xdd)
    dev[Y] = h * h / 8 * iabs_max(ydd)
    dev[PSI] = h * h / 8 * iabs_max(pdd)
    dev *= 1.0 + _REL_MARGIN
    chord = (c, G, cn, Gn, np.diag(dev)[:, [X, Y, PSI]])
    Gn = Gn[:, np.any(Gn != 0.0, axis=0)]
    return cn, Gn, chord


# ---------------------------------------------------------------------------------------
# helpers on raw (c, G)
