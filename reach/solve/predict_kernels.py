"""Compiled kernels (numba) of the others' prediction and the ego's occupancy boxes, equal to
the last bit to their Python references.

The conventions of :mod:`reach.solve.kernels`: each kernel is the same operations in the same
order as the Python function it replaces (``fastmath`` off, ``error_model="numpy"``), so the
soundness arguments of the reference carry over unchanged. What is reproduced of numpy rather
than approximated:

* ``np.minimum`` / ``np.maximum`` (:func:`_npmin`, :func:`_npmax`): NaN if either operand is
  NaN, else the strictly smaller / larger one, else (equal: signed zeros) the *second*
  operand; their ``reduce`` over rows and ``accumulate`` along a row fold in index order with
  the same rule; Python's ``min`` / ``max`` keep the first operand (:func:`_pymin`,
  :func:`_pymax`);
* ``np.clip`` (NaN passes), ``np.searchsorted(..., side="right")`` (NaN sorts last),
  ``np.linspace(0, M * 0.01, M + 1)`` (``i * step + 0``, the last point set to the stop),
  ``np.cumsum`` (sequential: its first value is the first term, not ``0 + term``);
* a sum over a row of generators is numpy's pairwise sum (``reach.solve.kernels._pairwise``);
* ``np.cos`` / ``np.sin`` of float64 arrays and ``math.cos`` / ``math.sin`` are the same libm
  calls here and in numba (checked by :func:`self_check`); ``math.hypot`` (Python's own
  algorithm) is left to the caller.

Which path runs: the same switch as :mod:`reach.solve.kernels` (``SIMPLEX_DRIVE_COMPILED=0``,
``kernels.set_enabled``): :func:`active` is whether these kernels run — the switch is on, they
compiled and :func:`self_check` agrees with the references. :func:`warm_up` compiles them (or
loads them from numba's cache) once per process; ``kernels.warm_up`` calls it, so a
:class:`rta.certify.Certifier`'s construction pays it, never a decision.

Kernels here:

* :func:`reach_live`: ``reach.occupancy.other_vehicles_reach_bounds`` for the vehicles not
  crashed (the crashed ones go through the one-vehicle reference, as in the reference): the
  travel bounds in both branches of each acceleration sign, the slip's lower Riemann sum over
  the direction tables (the tables themselves are the caller's: ``_direction_table``, cached),
  the lateral speed bound, the push, and the ``y_min``/``y_max`` clip;
* :func:`hulls`: ``reach.occupancy.ego_occupancy_hulls`` (the circumscribed circle beyond
  ``pi/2`` of heading radius taken from the caller's ``0.5 * hypot(L, W)``);
* :func:`chain`: the chain bound, the speed ranges, the push from behind and the footprint pads
  of ``rta.spec.prediction.predict_others`` (the vehicles' order is the caller's stable sort).
"""

from __future__ import annotations

import math
import time
from typing import Any

import numpy as np

from reach.solve import kernels as _kernels

__all__ = ["active", "warm_up", "self_check", "COMPILE_S", "reach_live", "hulls", "chain"]

#: seconds the first :func:`warm_up` of this process took (compile or cache load), or None
COMPILE_S: float | None = None

_STATE: dict[str, Any] = {"ok": None}
_TO_JIT: list[str] = []
_HALF_PI = math.pi / 2
#: the columns of :func:`reach_live`'s per-vehicle parameters
P_ALO, P_AHI, P_SMIN, P_SMAX, P_HMAX, P_LAT, P_PUSH, P_YMIN, P_YMAX, P_HASY, P_SLIP = range(11)
N_PARAMS = 11


def _jit(f: Any) -> Any:
    """Mark ``f`` for compilation by :func:`_compile_all` (as ``reach.solve.kernels._jit``)."""
    _TO_JIT.append(f.__name__)
    return f


def _compile_all() -> None:
    """Bind every marked function to its numba dispatcher, and the shared primitives
    (``_pairwise``) to those of :mod:`reach.solve.kernels`."""
    _kernels._compile_all()
    nb = _kernels.numba
    g = globals()
    g["_pairwise"] = _kernels._pairwise
    for name in _TO_JIT:
        f = g[name]
        if not isinstance(f, nb.core.dispatcher.Dispatcher):
            g[name] = nb.njit(cache=True, fastmath=False, error_model="numpy", nogil=True)(f)


_pairwise: Any = None  # bound to reach.solve.kernels._pairwise by _compile_all


# ----------------------------------------------------------------------------- primitives


@_jit
def _npmin(a: float, b: float) -> float:
    """``np.minimum(a, b)``: NaN propagates; on a tie the second operand."""
    if a != a:
        return a
    if b != b:
        return b
    return a if a < b else b


@_jit
def _npmax(a: float, b: float) -> float:
    """``np.maximum(a, b)``: NaN propagates; on a tie the second operand."""
    if a != a:
        return a
    if b != b:
        return b
    return a if a > b else b


@_jit
def _pymin(a: float, b: float) -> float:
    """Python's ``min(a, b)``."""
    return b if b < a else a


@_jit
def _pymax(a: float, b: float) -> float:
    """Python's ``max(a, b)``."""
    return b if b > a else a


@_jit
def _npclip(x: float, lo: float, hi: float) -> float:
    """``np.clip(x, lo, hi)`` of a float64 (NaN passes)."""
    if x != x:
        return x
    t = x if x > lo else lo
    return t if t < hi else hi


@_jit
def _search_right(grid: Any, v: float, inv_step: float) -> int:
    """``np.searchsorted(grid, v, side="right")`` on a sorted grid without NaN (a NaN ``v``
    sorts last: ``len(grid)``): started at ``v * inv_step`` (an evenly spaced grid's index)
    and moved until ``grid[i - 1] <= v < grid[i]``, the exact answer whatever the guess."""
    n = grid.shape[0]
    if v != v:
        return n
    x = v * inv_step
    i = 0 if not (x > 0.0) else (n if x >= n else int(x) + 1)
    while i < n and not (v < grid[i]):
        i += 1
    while i > 0 and v < grid[i - 1]:
        i -= 1
    return i


@_jit
def _travel(v0: float, t: float, a: float, vlim: float, fast: bool) -> float:
    """One element of ``other_vehicles_reach_bounds.travel``: the fastest (``fast``, ``a`` =
    ``a_hi``, ``vlim`` = ``vmax``) or slowest path length at ``t``."""
    if fast:
        ts = (vlim - v0) / a if a > 0 else math.inf
    else:
        ts = (v0 - vlim) / (-a) if a < 0 else math.inf
    if t <= ts:
        return v0 * t + 0.5 * a * t * t
    return v0 * ts + 0.5 * a * ts * ts + vlim * (t - ts)


# ----------------------------------------------------------------------------- the others' reach


@_jit
def reach_live(S: Any, live: Any, P: Any, ctabs: Any, theta0: Any, gidx: Any, t: Any, pe: float, ve: float,
               grid: Any, lower: Any, upper: Any) -> None:
    """``other_vehicles_reach_bounds`` of the vehicles ``live`` (rows of ``S``), written into
    ``lower`` / ``upper`` (shape ``(n, T, 2)``); ``P[k]``: vehicle ``live[k]``'s parameters
    (columns ``P_*``); a slipping vehicle's direction table ``tab``: ``ctabs[gidx[k]]`` is
    ``np.cos(tab)`` (the reference's ``np.cos`` of the gathered table values, elementwise) and
    ``theta0[gidx[k]]`` is ``tab[0]``.

    Two vehicles' speed bounds ``v_f``, ``v_s`` equal to the bit (no speed error) give equal
    terms: the second pass of the reference's ``min`` over them is skipped (``min(x, x) = x``)."""
    T = t.shape[0]
    nl = live.shape[0]
    ng = grid.shape[0]
    gmax = grid[ng - 1]
    inv_step = (ng - 1) / gmax if gmax > 0.0 else 0.0
    # the slip's grid: M, tau = linspace(0, M * 0.01, M + 1), idx_t = clip(floor(t / 0.01 + 1e-9), 0, M)
    M = 0
    tau = np.zeros(1)
    idx_t = np.zeros(T, dtype=np.int64)
    if T > 0:
        t_end = t[0]
        for j in range(1, T):
            if t[j] > t_end or t[j] != t[j]:
                t_end = t[j]
        M = int(math.ceil(t_end / 0.01 - 1e-9))
        tau = np.empty(M + 1)
        if M > 0:
            stop = M * 0.01
            step = (stop - 0.0) / M
            for m in range(M + 1):
                tau[m] = float(m) * step + 0.0
            tau[M] = stop
        else:
            tau[0] = 0.0 * (0.0 - 0.0) + 0.0
        for j in range(T):
            q = int(math.floor(t[j] / 0.01 + 1e-9))
            idx_t[j] = 0 if q < 0 else (M if q > M else q)
    x_lo = np.empty(T)
    s_hi = np.empty(T)
    out = np.empty(T)
    g = np.empty(M + 1)
    D = np.empty(M + 1)
    for k in range(nl):
        i = live[k]
        a_lo, a_hi = P[k, P_ALO], P[k, P_AHI]
        s_min, s_max = P[k, P_SMIN], P[k, P_SMAX]
        h = _npmin(_npmax(P[k, P_HMAX], abs(S[i, 2])), _HALF_PI)
        v_f = _npmax(S[i, 3] - ve, 0.0)
        v_s = _npmax(S[i, 3] + ve, 0.0)
        vmax_f, vmin_f = _npmax(s_max, v_f), _npmin(s_min, v_f)
        vmax_s, vmin_s = _npmax(s_max, v_s), _npmin(s_min, v_s)
        ch = math.cos(h)
        for j in range(T):
            lo_f = _travel(v_f, t[j], a_lo, vmin_f, False)
            hi_f = _travel(v_f, t[j], a_hi, vmax_f, True)
            lo_s = _travel(v_s, t[j], a_lo, vmin_s, False)
            hi_s = _travel(v_s, t[j], a_hi, vmax_s, True)
            s_hi[j] = _npmax(hi_f, hi_s)
            m = _npmin(lo_f, lo_s)
            x_lo[j] = _npmin(m * ch, m)
        theta = h
        if P[k, P_SLIP] != 0.0 and T > 0:
            ctab = ctabs[gidx[k]]
            for j in range(T):
                out[j] = math.inf
            passes = 1 if (v_f == v_s and math.copysign(1.0, v_f) == math.copysign(1.0, v_s)) else 2
            for which in range(passes):
                v0 = v_f if which == 0 else v_s
                vmin_k = _npmin(s_min, v0)
                ts = (v0 - vmin_k) / (-a_lo) if a_lo < 0.0 else math.inf
                if math.isfinite(ts):
                    Mv = int(_npmin(float(M), math.ceil(ts / 0.01) + 2.0))
                else:
                    Mv = M
                for m in range(Mv + 1):
                    v_lo = _npmax(v0 + a_lo * tau[m], vmin_k)
                    vi = _search_right(grid, _npclip(v_lo, 0.0, gmax), inv_step) - 1
                    vi = 0 if vi < 0 else (ng - 1 if vi > ng - 1 else vi)
                    g[m] = v_lo * ctab[vi]
                D[0] = 0.0
                for m in range(1, Mv + 1):
                    D[m] = g[m] * 0.01 if m == 1 else D[m - 1] + g[m] * 0.01
                g_floor = g[Mv] * 0.01
                for j in range(T):
                    jj = idx_t[j] if idx_t[j] < Mv else Mv
                    base = D[jj]
                    if idx_t[j] > Mv:
                        val = base + g_floor * float(idx_t[j] - Mv)
                    else:
                        val = base
                    out[j] = _npmin(out[j], val)
            for j in range(T):
                x_lo[j] = out[j]
            theta = theta0[gidx[k]]
        sth = math.sin(_npmin(theta, _HALF_PI))
        lat = P[k, P_LAT]
        lat_finite = math.isfinite(lat)
        push = P[k, P_PUSH]
        has_y = P[k, P_HASY] != 0.0
        y_lo_clip = _pymin(P[k, P_YMIN], S[i, 1] - pe)
        y_hi_clip = _pymax(P[k, P_YMAX], S[i, 1] + pe)
        for j in range(T):
            dy = _npmax(s_hi[j], 0.0) * sth
            if lat_finite:
                dy = _npmin(dy, lat * t[j])
            lower[i, j, 0] = S[i, 0] + x_lo[j] - pe
            upper[i, j, 0] = S[i, 0] + s_hi[j] + pe + push
            ly = S[i, 1] - dy - pe
            uy = S[i, 1] + dy + pe
            if has_y:
                ly = _npmax(ly, y_lo_clip)
                uy = _npmin(uy, y_hi_clip)
            lower[i, j, 1] = ly
            upper[i, j, 1] = uy


# ----------------------------------------------------------------------------- the ego's boxes


@_jit
def hulls(C: Any, G: Any, widths: Any, L: float, W: float, r_circ: float, lo: Any, hi: Any) -> None:
    """``ego_occupancy_hulls``: set ``j`` has centre ``C[j]`` (x, y, heading first) and the
    next ``widths[j]`` columns of ``G`` (rows x, y, heading first) as generators; ``r_circ`` is
    ``0.5 * hypot(L, W)`` (the circumscribed circle). The sums are over the generators'
    absolute values in a contiguous buffer (numpy's pairwise sum of ``np.abs(G[:3])[k]``)."""
    n = widths.shape[0]
    p_max = 0
    for j in range(n):
        if widths[j] > p_max:
            p_max = widths[j]
    buf = np.empty((3, p_max))
    o = 0
    for j in range(n):
        p = widths[j]
        for r in range(3):
            for q in range(p):
                buf[r, q] = abs(G[r, o + q])
        sx = 0.0 + _pairwise(buf[0], 0, p)
        sy = 0.0 + _pairwise(buf[1], 0, p)
        dpsi = _pymax(0.0 + _pairwise(buf[2], 0, p), 0.0)
        if dpsi >= _HALF_PI:
            hx = r_circ
            hy = r_circ
        else:
            s = math.sin(dpsi)
            hx = 0.5 * L + 0.5 * W * s
            hy = 0.5 * L * s + 0.5 * W
        cpsi = abs(math.cos(C[j, 2]))
        spsi = abs(math.sin(C[j, 2]))
        rx = sx + cpsi * hx + spsi * hy
        ry = sy + spsi * hx + cpsi * hy
        lo[j, 0] = C[j, 0] - rx
        hi[j, 0] = C[j, 0] + rx
        lo[j, 1] = C[j, 1] - ry
        hi[j, 1] = C[j, 1] + ry
        o += p


# ----------------------------------------------------------------------------- the chain


@_jit
def chain(order_front: Any, order_back: Any, V: Any, crashed: Any, t: Any, c_lo: Any, c_hi: Any, Q: Any,
          v_lo: Any, v_hi: Any, o_lo: Any, o_hi: Any, has_ahead: Any) -> None:
    """The chain bound (``c_lo`` lowered in place, from the front: ``order_front``), the speed
    ranges ``v_lo`` / ``v_hi``, the push (``c_hi`` raised in place, from the back:
    ``order_back``) and the footprint boxes ``o_lo`` / ``o_hi`` of ``predict_others``.

    ``V`` rows (one column per vehicle): x now, the band's y_lo and y_hi, width, length, speed,
    the measured heading (the pad's), the bounds' heading bound; ``Q``: the ego's chain bound,
    the ego's x, ``chain_gap_max_m``, ``impact_push_s``, ``reverse_speed_max_mps``, the
    acceleration and speed bounds (min, max, min, max), the speed error."""
    x0, band_lo, band_hi, widths, lengths, speeds, headings, heading_max = V[0], V[1], V[2], V[3], V[4], V[5], V[6], V[7]
    ego_low, ego_x, chain_gap, impact_push_s, reverse_max = Q[0], Q[1], Q[2], Q[3], Q[4]
    accel_min, accel_max, speed_min, speed_max, se = Q[5], Q[6], Q[7], Q[8], Q[9]
    n = x0.shape[0]
    T = t.shape[0]
    lane_lo = np.empty(n)
    lane_hi = np.empty(n)
    for i in range(n):
        lane_lo[i] = band_lo[i] - widths[i] / 2
        lane_hi[i] = band_hi[i] + widths[i] / 2
    low = np.empty((n, T))
    acc = np.empty(T)
    for q in range(n):
        i = order_front[q]
        n_ahead = 0
        lmax = 0.0
        for r in range(n):
            if r == i or not (x0[r] > x0[i]):
                continue
            if not (lane_lo[i] <= lane_hi[r] and lane_hi[i] >= lane_lo[r]):
                continue
            if n_ahead == 0:
                lmax = lengths[r]
                for j in range(T):
                    acc[j] = low[r, j]
            else:
                lmax = _npmax(lmax, lengths[r])
                for j in range(T):
                    acc[j] = _npmin(acc[j], low[r, j])
            n_ahead += 1
        if crashed[i]:
            if n_ahead > 0:
                touch = 0.5 * (lengths[i] + lmax)
                dp = impact_push_s * reverse_max
                for j in range(T):
                    c_lo[i, j, 0] = _npmin(c_lo[i, j, 0], acc[j] - touch - dp)
        else:
            ego = ego_x > x0[i]
            if n_ahead > 0:
                for j in range(T):
                    a = acc[j] - chain_gap
                    if ego:
                        a = _npmin(a, ego_low)
                    c_lo[i, j, 0] = _npmin(c_lo[i, j, 0], a)
                has_ahead[i] = True
            elif ego:
                for j in range(T):
                    c_lo[i, j, 0] = _npmin(c_lo[i, j, 0], ego_low)
                has_ahead[i] = True
        m = c_lo[i, 0, 0] if T > 0 else 0.0
        for j in range(T):
            m = c_lo[i, j, 0] if j == 0 else _npmin(m, c_lo[i, j, 0])
            low[i, j] = m
    v_push = np.empty((n, T))
    for i in range(n):
        v0_lo = speeds[i] - se
        v0_hi = speeds[i] + se
        floor_lo = _npmin(speed_min, _npmax(v0_lo, 0.0))
        top = _npmax(speed_max, v0_hi)
        for j in range(T):
            lo_ = _npmax(v0_lo + accel_min * t[j], floor_lo)
            if has_ahead[i]:
                lo_ = _npmin(lo_, -reverse_max)
            hi_ = _npmax(_npmin(top, v0_hi + accel_max * t[j]), lo_)
            if crashed[i]:
                lo_ = _npmin(v0_lo, 0.0)
                hi_ = _npmax(v0_hi, 0.0)
            v_lo[i, j] = lo_
            v_hi[i, j] = hi_
        m = 0.0
        for j in range(T):
            x = _npmax(v_hi[i, j], 0.0)
            m = x if j == 0 else _npmax(m, x)
            v_push[i, j] = m
    high = np.empty((n, T))
    hmax_ = np.empty(T)
    vmax_ = np.empty(T)
    for q in range(n):
        i = order_back[q]
        n_behind = 0
        lmax = 0.0
        for r in range(n):
            if r == i or not (x0[r] < x0[i]):
                continue
            if not (lane_lo[i] <= lane_hi[r] and lane_hi[i] >= lane_lo[r]):
                continue
            if n_behind == 0:
                lmax = lengths[r]
                for j in range(T):
                    hmax_[j] = high[r, j]
                    vmax_[j] = v_push[r, j]
            else:
                lmax = _npmax(lmax, lengths[r])
                for j in range(T):
                    hmax_[j] = _npmax(hmax_[j], high[r, j])
                    vmax_[j] = _npmax(vmax_[j], v_push[r, j])
            n_behind += 1
        if n_behind > 0:
            gap = 0.5 * (lengths[i] + lmax)
            for j in range(T):
                c_hi[i, j, 0] = _npmax(c_hi[i, j, 0], hmax_[j] + gap + impact_push_s * vmax_[j])
        m = 0.0
        for j in range(T):
            m = c_hi[i, j, 0] if j == 0 else _npmax(m, c_hi[i, j, 0])
            high[i, j] = m
    for i in range(n):
        # other_vehicle_footprint_pad: the footprint rotated by any heading the bounds allow
        psi0 = abs(headings[i])
        h = psi0 if crashed[i] else _pymax(heading_max[i], psi0)
        h = _pymin(h, _HALF_PI - 1e-12)
        s = math.sin(h)
        hx = 0.5 * lengths[i] + 0.5 * widths[i] * s
        hy = 0.5 * lengths[i] * s + 0.5 * widths[i]
        for j in range(T):
            o_lo[i, j, 0] = c_lo[i, j, 0] - hx
            o_lo[i, j, 1] = c_lo[i, j, 1] - hy
            o_hi[i, j, 0] = c_hi[i, j, 0] + hx
            o_hi[i, j, 1] = c_hi[i, j, 1] + hy


# ----------------------------------------------------------------------------- switch


def active() -> bool:
    """Whether these kernels run: the shared switch (``reach.solve.kernels.enabled``) is on and
    they compiled and agree with the references (compiling them on the first call if needed)."""
    if not _kernels.enabled():
        return False
    ok = _STATE["ok"]
    if ok is None:
        ok = warm_up()
    return bool(ok)


def self_check() -> bool:
    """Whether the kernels equal their references bit for bit on a few inputs covering their
    branches (slipping or not, a crashed vehicle, bands, a lateral speed bound; the hulls of
    small and wide heading radii; the math library included)."""
    from reach import occupancy as occ
    from reach.sets.zonotope import Zonotope

    rng = np.random.default_rng(20240611)
    t = np.append(0.1 * np.arange(21), 70.0)
    for case in range(6):
        n = 5
        S = np.column_stack([rng.uniform(0, 200, n), rng.uniform(0, 12, n), rng.uniform(-0.3, 0.3, n),
                             rng.uniform(0, 30, n)])
        S[0, 3] = 0.0
        B = [occ.OtherVehicleBounds(slip_max_rad=0.3 if (case + k) % 2 else 0.0, heading_from_steering=k % 3 == 0,
                                    lateral_offset_max_m=5.0, y_min_m=0.0 if k % 2 else None,
                                    y_max_m=8.0 if k % 2 else None, crashed=(case == 3 and k == 2),
                                    lateral_speed_max_mps=2.0 if k == 4 else math.inf, impact_push_max_m=0.5 * k)
             for k in range(n)]
        kw = {"position_error_m": 0.2 * (case % 2), "speed_error_mps": 0.5 * (case % 3)}
        ref = occ._other_vehicles_reach_bounds_reference(S, B, t, **kw)
        got = occ._other_vehicles_reach_bounds_compiled(S, B, t, **kw)
        if not all(_same(a, b) for a, b in zip(ref, got)):
            return False
    sets = [Zonotope._trusted(rng.normal(0, 3, 4), rng.normal(0, s, (4, p)))
            for s in (0.01, 0.5, 2.0) for p in (1, 7, 9, 130)]
    ref = occ._ego_occupancy_hulls_reference(sets, 5.0, 2.0)
    got = occ._ego_occupancy_hulls_compiled(sets, 5.0, 2.0)
    return all(_same(a, b) for a, b in zip(ref, got))


def _same(a: np.ndarray, b: np.ndarray) -> bool:
    """Equal to the bit (NaN where NaN, signed zeros included)."""
    return a.shape == b.shape and np.array_equal(a, b, equal_nan=True) and \
        np.array_equal(np.signbit(a), np.signbit(b))


def warm_up() -> bool:
    """Compile (or load from numba's cache) these kernels once per process and check them
    (:func:`self_check`); returns whether they can run. ``reach.solve.kernels.warm_up`` calls
    it. Records the seconds of the first call in :data:`COMPILE_S`."""
    global COMPILE_S
    if _STATE["ok"] is not None:
        return bool(_STATE["ok"])
    if not _kernels.AVAILABLE:
        _STATE["ok"] = False
        return False
    t0 = time.perf_counter()
    try:
        _compile_all()
        ok = self_check()
        if ok:
            ok = _check_chain()
    except Exception:  # a kernel that does not compile here: the references run
        ok = False
    COMPILE_S = time.perf_counter() - t0
    _STATE["ok"] = ok
    return ok


def _check_chain() -> bool:
    """Compile :func:`chain` with the argument types ``rta.spec.prediction`` passes (its equality
    with ``predict_others`` is tested on captured decisions: ``tests/reach/test_predict_kernels.py``)."""
    n, T = 3, 4
    t = np.arange(T, dtype=np.float64)
    V = np.array([[0.0, 10.0, 20.0], [2.0, 2.0, 2.0], [6.0, 6.0, 6.0], [2.0, 2.0, 2.0], [5.0, 5.0, 5.0],
                  [10.0, 0.0, 20.0], [0.1, -0.2, 0.0], [0.3, 0.3, 0.3]])
    Q = np.array([-10.0, 1.0, 12.0, 0.05, 2.0, -6.0, 6.0, 0.0, 40.0, 0.5])
    c_lo = np.zeros((n, T, 2))
    c_hi = np.ones((n, T, 2))
    v_lo, v_hi = np.empty((n, T)), np.empty((n, T))
    o_lo, o_hi = np.empty((n, T, 2)), np.empty((n, T, 2))
    chain(np.array([2, 1, 0], dtype=np.int64), np.array([0, 1, 2], dtype=np.int64), V,
          np.array([False, True, False]), t, c_lo, c_hi, Q, v_lo, v_hi, o_lo, o_hi, np.zeros(n, dtype=np.bool_))
    return bool(np.all(np.isfinite(o_lo)) and np.all(np.isfinite(v_hi)))
