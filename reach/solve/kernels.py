"""Compiled kernels (numba) of the reach's hot loops, equal to the last bit to their Python
references.

Each kernel is the same operations in the same order as the Python function it replaces
(``fastmath`` off, numba's ``error_model="numpy"``): IEEE rounding as in the reference, so the
soundness arguments of the reference carry over unchanged. Two details of numpy are reproduced
rather than approximated:

* a sum over a contiguous float64 axis (``np.abs(G).sum(axis=1)``, ``np.abs(g).sum()``) is
  numpy's *pairwise* summation (blocks of 8 accumulators up to 128 elements, halves above;
  the reduction starts from the identity 0.0): :func:`_pairwise`;
* a 1-D ``g @ e`` is BLAS ``ddot`` in numpy and in numba (``np.dot``) alike.

Python's ``min(a, b)`` / ``max(a, b)`` keep the first argument unless the second is strictly
smaller / larger (:func:`_pmin`, :func:`_pmax`): the same choice for signed zeros and NaN.

Which path runs: the compiled one when numba imports, the kernels compile and
:func:`self_check` agrees with the reference; ``SIMPLEX_DRIVE_COMPILED=0`` in the environment
(read at import) forces the Python reference, as does :func:`set_enabled(False) <set_enabled>`.
:data:`euler_substep` is the dispatch point (``None``: the reference runs). Compilation is
lazy and once per process (numba's ``cache=True`` keeps it across processes):
:func:`warm_up` pays it up front (the :class:`rta.certify.Certifier` calls it at construction)
and records the seconds it took in :data:`COMPILE_S`.

Kernels here: the Euler sub-step of ``reach.solve.substep._euler_substep`` (the linearisation,
its Lagrange remainders, the speed clip in all its branches — inside, beyond one limit, the
straddle of one limit with its exact one-constraint LP, both limits — and the rounding margins).
"""

from __future__ import annotations

import importlib.util
import math
import os
import time
from typing import Any

import numpy as np

__all__ = ["AVAILABLE", "COMPILE_S", "enabled", "set_enabled", "ensure_compiled", "warm_up", "self_check",
           "euler_substep", "period_kernel", "flowpipe_kernel"]

#: whether numba is installed (it is imported, and the kernels compiled, on :func:`warm_up`)
AVAILABLE = importlib.util.find_spec("numba") is not None
numba: Any = None

#: seconds the first :func:`warm_up` of this process took (compile or cache load), or None
COMPILE_S: float | None = None
#: the Euler sub-step kernel while the compiled path is on, else None (the reference runs)
euler_substep: Any = None

_WANTED = os.environ.get("SIMPLEX_DRIVE_COMPILED", "1").strip().lower() not in ("0", "false", "no", "off")
_STATE: dict[str, Any] = {"ok": None}
_TWO_PI = 2.0 * math.pi
_TO_JIT: list[str] = []


def _jit(f: Any) -> Any:
    """Mark ``f`` for compilation: :func:`_compile_all` replaces it by its numba dispatcher
    (importing numba then, not at this module's import)."""
    _TO_JIT.append(f.__name__)
    return f


def _compile_all() -> None:
    """Import numba and bind every marked function to its dispatcher (compiled lazily on its
    first call, or loaded from numba's cache); the kernels call each other through these
    module globals, resolved when the caller compiles."""
    global numba
    import numba as nb

    numba = nb
    g = globals()
    for name in _TO_JIT:
        f = g[name]
        if not isinstance(f, nb.core.dispatcher.Dispatcher):
            g[name] = nb.njit(cache=True, fastmath=False, error_model="numpy", nogil=True)(f)


# ----------------------------------------------------------------------------- primitives


@_jit
def _pairwise_block(a: Any, lo: int, n: int) -> float:
    """numpy's ``pairwise_sum_DOUBLE`` of ``a[lo:lo+n]`` for ``n <= 128``."""
    if n < 8:
        res = 0.0
        for i in range(n):
            res += a[lo + i]
        return res
    r0 = a[lo]
    r1 = a[lo + 1]
    r2 = a[lo + 2]
    r3 = a[lo + 3]
    r4 = a[lo + 4]
    r5 = a[lo + 5]
    r6 = a[lo + 6]
    r7 = a[lo + 7]
    i = 8
    m = n - (n % 8)
    while i < m:
        r0 += a[lo + i]
        r1 += a[lo + i + 1]
        r2 += a[lo + i + 2]
        r3 += a[lo + i + 3]
        r4 += a[lo + i + 4]
        r5 += a[lo + i + 5]
        r6 += a[lo + i + 6]
        r7 += a[lo + i + 7]
        i += 8
    res = ((r0 + r1) + (r2 + r3)) + ((r4 + r5) + (r6 + r7))
    while i < n:
        res += a[lo + i]
        i += 1
    return res


@_jit
def _pairwise(a: Any, lo: int, n: int) -> float:
    """numpy's pairwise sum of ``a[lo:lo+n]`` (``pairwise_sum_DOUBLE``, without the identity):
    blocks of at most 128 summed by :func:`_pairwise_block`; above, the two halves (the first
    a multiple of 8) summed left + right. Written without recursion (an explicit stack), which
    numba's cache does not load reliably."""
    if n <= 128:
        return _pairwise_block(a, lo, n)
    s_lo = np.empty(128, dtype=np.int64)
    s_n = np.empty(128, dtype=np.int64)
    s_st = np.empty(128, dtype=np.int64)
    vals = np.empty(128)
    sp = 0
    vp = 0
    s_lo[0], s_n[0], s_st[0] = lo, n, 0
    sp = 1
    while sp > 0:
        t = sp - 1
        ll, m, st = s_lo[t], s_n[t], s_st[t]
        if m <= 128:
            vals[vp] = _pairwise_block(a, ll, m)
            vp += 1
            sp -= 1
            continue
        n2 = m // 2
        n2 -= n2 % 8
        if st == 0:
            s_st[t] = 1
            s_lo[sp], s_n[sp], s_st[sp] = ll, n2, 0
            sp += 1
        elif st == 1:
            s_st[t] = 2
            s_lo[sp], s_n[sp], s_st[sp] = ll + n2, m - n2, 0
            sp += 1
        else:
            vals[vp - 2] = vals[vp - 2] + vals[vp - 1]
            vp -= 1
            sp -= 1
    return vals[0]


@_jit
def _sum(a: Any) -> float:
    """``float(a.sum())`` of a contiguous 1-D float64 array (plus the identity, as numpy)."""
    return 0.0 + _pairwise(a, 0, a.shape[0])


@_jit
def _abs_sum(a: Any) -> float:
    """``float(np.abs(a).sum())``."""
    t = np.empty(a.shape[0])
    for j in range(a.shape[0]):
        t[j] = abs(a[j])
    return 0.0 + _pairwise(t, 0, t.shape[0])


@_jit
def _dot_strided(x: Any, y: Any) -> float:
    """``x @ y`` as BLAS ``ddot`` computes it when ``x`` is a strided view (a row of a
    Fortran-ordered matrix): OpenBLAS's loop for non-unit increments, four products at a time
    into two sums. (The unit-stride case is ``np.dot``, the same BLAS as numpy's.)"""
    n = x.shape[0]
    t1 = 0.0
    t2 = 0.0
    n1 = n & -4
    i = 0
    while i < n1:
        m1 = y[i] * x[i]
        m2 = y[i + 1] * x[i + 1]
        m3 = y[i + 2] * x[i + 2]
        m4 = y[i + 3] * x[i + 3]
        t1 += m1 + m3
        t2 += m2 + m4
        i += 4
    while i < n:
        t1 += y[i] * x[i]
        i += 1
    return t1 + t2


@_jit
def _pmin(a: float, b: float) -> float:
    return b if b < a else a


@_jit
def _pmax(a: float, b: float) -> float:
    return b if b > a else a


@_jit
def _sign(x: float) -> float:
    """``np.sign`` of a float64 (0.0 for both zeros, NaN for NaN)."""
    if x > 0.0:
        return 1.0
    if x < 0.0:
        return -1.0
    if x == 0.0:
        return 0.0
    return x


@_jit
def _icos(lo: float, hi: float) -> tuple[float, float, bool]:
    """``reach.interval_arith.icos``; the flag is False where the reference would raise."""
    if hi - lo >= _TWO_PI:
        return -1.0, 1.0, True
    if not (math.isfinite(lo) and math.isfinite(hi)):
        return 0.0, 0.0, False
    c1, c2 = math.cos(lo), math.cos(hi)
    out_lo, out_hi = _pmin(c1, c2), _pmax(c1, c2)
    k = math.ceil(lo / math.pi)
    while k * math.pi <= hi:
        if k % 2 == 0:
            out_hi = 1.0
        else:
            out_lo = -1.0
        k += 1
    return out_lo, out_hi, True


@_jit
def _isin(lo: float, hi: float) -> tuple[float, float, bool]:
    """``reach.interval_arith.isin``; the flag is False where the reference would raise."""
    if hi - lo >= _TWO_PI:
        return -1.0, 1.0, True
    if not (math.isfinite(lo) and math.isfinite(hi)):
        return 0.0, 0.0, False
    s1, s2 = math.sin(lo), math.sin(hi)
    out_lo, out_hi = _pmin(s1, s2), _pmax(s1, s2)
    k = math.ceil((lo - math.pi / 2) / math.pi)
    while math.pi / 2 + k * math.pi <= hi:
        if k % 2 == 0:
            out_hi = 1.0
        else:
            out_lo = -1.0
        k += 1
    return out_lo, out_hi, True


@_jit
def _imul(a0: float, a1: float, b0: float, b1: float) -> tuple[float, float]:
    """``reach.interval_arith.imul``: Python's ``min``/``max`` over the four products."""
    p0, p1, p2, p3 = a0 * b0, a0 * b1, a1 * b0, a1 * b1
    lo = p0
    if p1 < lo:
        lo = p1
    if p2 < lo:
        lo = p2
    if p3 < lo:
        lo = p3
    hi = p0
    if p1 > hi:
        hi = p1
    if p2 > hi:
        hi = p2
    if p3 > hi:
        hi = p3
    return lo, hi


@_jit
def _iabs_max(lo: float, hi: float) -> float:
    return _pmax(abs(lo), abs(hi))


@_jit
def _nhq(lo: float, hi: float, q: float) -> tuple[float, float]:
    """``reach.solve.substep._neg_half_q``."""
    return -0.5 * q * _pmax(hi, 0.0), -0.5 * q * _pmin(lo, 0.0)


# ----------------------------------------------------------------------------- the speed clip


@_jit
def _max_linear_given(fc: float, f: Any, g: Any, h: float, g_strided: bool) -> float:
    """``reach.solve.substep._max_linear_given``; ``g_strided``: the reference's ``g`` is a
    strided view (its ``g @ e`` is BLAS's strided loop)."""
    p = f.shape[0]
    e = np.empty(p)
    for j in range(p):
        if f[j] > 0:
            e[j] = 1.0
        elif f[j] < 0:
            e[j] = -1.0
        else:
            e[j] = -_sign(g[j])
    excess = (_dot_strided(g, e) if g_strided else np.dot(g, e)) - h
    fabs = _abs_sum(f)
    val = fc + fabs
    if excess <= 0.0:
        return val + 1e-12 * (1.0 + abs(val))
    avail_all = np.empty(p)
    for j in range(p):
        avail_all[j] = abs(g[j]) * abs(e[j] + _sign(g[j]))
    m = 0
    for j in range(p):
        if avail_all[j] > 0:
            m += 1
    idx = np.empty(m, dtype=np.int64)
    avail = np.empty(m)
    m = 0
    for j in range(p):
        if avail_all[j] > 0:
            idx[m] = j
            avail[m] = avail_all[j]
            m += 1
    if _sum(avail) < excess * (1.0 - 1e-12):
        return -math.inf
    cost = np.empty(m)
    for q in range(m):
        cost[q] = abs(f[idx[q]]) / abs(g[idx[q]])
    # np.argsort(cost, kind="stable"): insertion sort (stable)
    order = np.empty(m, dtype=np.int64)
    for q in range(m):
        order[q] = q
    for q in range(1, m):
        cur = order[q]
        s = q - 1
        while s >= 0 and cost[order[s]] > cost[cur]:
            order[s + 1] = order[s]
            s -= 1
        order[s + 1] = cur
    for q in range(m):
        jj = order[q]
        take = _pmin(avail[jj], excess)
        val -= take * cost[jj]
        excess -= take
        if excess <= 0.0:
            break
    return val + 1e-9 * (1.0 + abs(val) + fabs)


@_jit
def _straddle(cn: Any, Gn: Any, p0: int, zc: float, zg: Any, zb: float, sign: float, dt: float) -> tuple[float, float]:
    """``reach.solve.substep._straddle`` (rows 4 = A and 3 = V of ``(cn, Gn)`` in place)."""
    zr = _abs_sum(zg)
    zl, zu = zc - zr, zc + zr
    if zu <= 0.0 or zb <= 0.0:
        return 0.0, 0.0
    if zl >= 0.0:
        uc = zc
        ug = zg
    else:
        lam = zu / (zu - zl)
        uc = lam * (zc - zl)
        ug = np.empty(p0)
        for j in range(p0):
            ug[j] = lam * zg[j]
    umax = uc + _abs_sum(ug)
    w = _pmin(umax, zb)
    ga = Gn[4, :p0].copy()
    gvd = np.empty(p0)
    for j in range(p0):
        gvd[j] = Gn[3, j] / dt
    cands = np.empty(2 + 2 * p0)
    cands[0] = 0.0
    cands[1] = 1.0
    nc = 2
    for j in range(p0):
        if ug[j] != 0.0:
            x = -sign * ga[j] / ug[j]
            if 0.0 < x < 1.0:
                cands[nc] = x
                nc += 1
    for j in range(p0):
        if ug[j] != 0.0:
            x = -sign * gvd[j] / ug[j]
            if 0.0 < x < 1.0:
                cands[nc] = x
                nc += 1
    ks = np.sort(cands[:nc])
    t = np.empty(p0)
    have = False
    best_cost = 0.0
    best_k = 0.0
    best_rho = 0.0
    prev = 0.0
    for q in range(nc):
        k = ks[q]
        if q > 0 and k == prev:
            continue  # a set: each value once
        prev = k
        rho = 0.5 * ((1.0 - k) * w + k * umax)
        sk = sign * k
        for j in range(p0):
            t[j] = abs(ga[j] + sk * ug[j])
        cost_a = 0.0 + _pairwise(t, 0, p0)
        for j in range(p0):
            t[j] = abs(gvd[j] + sk * ug[j])
        cost = cost_a + (0.0 + _pairwise(t, 0, p0)) + 2.0 * rho
        if not have or cost < best_cost - 1e-15:
            have = True
            best_cost, best_k, best_rho = cost, k, rho
    k = best_k
    m = 0.5 * ((1.0 - k) * w - k * umax)
    rho = best_rho + 1e-12 * (1.0 + abs(m) + umax)
    for row, f in ((4, 1.0), (3, dt)):
        cn[row] += sign * f * (k * uc + m)
        sfk = sign * f * k
        for j in range(p0):
            Gn[row, j] += sfk * ug[j]
    return 0.0, rho


@_jit
def _saturation(c: Any, G: Any, cn: Any, Gn: Any, r: Any, dt: float, vmin: float, vmax: float,
                f_order: bool) -> tuple[float, float]:
    """``reach.solve.substep._saturation`` (``clip_actions`` on rows A and V, in place);
    ``f_order``: ``G`` is Fortran-ordered in the reference (its row ``G[V]`` a strided view)."""
    A, V = 4, 3
    v_lo, v_hi = c[V] - r[V], c[V] + r[V]
    a_lo, a_hi = c[A] - r[A], c[A] + r[A]
    if v_lo >= vmin and v_hi <= vmax:
        return 0.0, 0.0
    p0 = G.shape[1]
    gsum = np.empty(p0)
    for j in range(p0):
        gsum[j] = G[A, j] + G[V, j]
    gneg = np.empty(p0)
    for j in range(p0):
        gneg[j] = -gsum[j]
    if v_lo > vmax or v_hi < vmin:
        if v_lo > vmax:
            zc, zg, sign = c[A] + c[V] - vmax, gsum, -1.0
        else:
            zc, zg, sign = vmin - c[V] - c[A], gneg, 1.0
        zr = _abs_sum(zg)
        zl, zu = zc - zr, zc + zr
        if zu <= 0.0:
            return 0.0, 0.0
        if zl >= 0.0:
            lam, mu = 1.0, 0.0
        else:
            lam = zu / (zu - zl)
            mu = -lam * zl / 2.0
        for row, k in ((A, 1.0), (V, dt)):
            cn[row] += sign * k * (lam * zc + mu)
            skl = sign * k * lam
            for j in range(p0):
                Gn[row, j] += skl * zg[j]
        return 0.0, mu
    gv = G[V].copy()
    gvn = np.empty(p0)
    for j in range(p0):
        gvn[j] = -G[V, j]
    if v_hi > vmax and v_lo >= vmin:
        zc = c[A] + c[V] - vmax
        zb = _max_linear_given(zc, gsum, gvn, c[V] - vmax, False)
        return _straddle(cn, Gn, p0, zc, gsum, _pmin(zb, a_hi + v_hi - vmax), -1.0, dt)
    if v_lo < vmin and v_hi <= vmax:
        zc = vmin - c[V] - c[A]
        zb = _max_linear_given(zc, gneg, gv, vmin - c[V], f_order)
        return _straddle(cn, Gn, p0, zc, gneg, _pmin(zb, vmin - v_lo - a_lo), 1.0, dt)
    lo = 0.0
    hi = 0.0
    if v_hi > vmax:
        zmax = _max_linear_given(c[A] + c[V] - vmax, gsum, gvn, c[V] - vmax, False)
        lo = -_pmax(0.0, _pmin(zmax, a_hi + v_hi - vmax))
    if v_lo < vmin:
        zmax = _max_linear_given(vmin - c[V] - c[A], gneg, gv, vmin - c[V], f_order)
        hi = _pmax(0.0, _pmin(zmax, vmin - v_lo - a_lo))
    return 0.5 * (lo + hi), 0.5 * (hi - lo)


# ----------------------------------------------------------------------------- the Euler sub-step


@_jit
def _euler_substep_kernel(c: Any, G: Any, dt: float, lr: float, vmin: float, vmax: float, rel: float,
                          absm: float, rem_scale: float, f_order: bool) -> tuple[bool, Any, Any, Any]:
    """``reach.solve.substep._euler_substep`` on float64 ``(c, G)``, ``G`` C-contiguous or
    (``f_order``) Fortran-ordered — numpy sums the rows of ``|G|`` pairwise in the first case and
    one column after the other in the second, and the kernel follows it: returns
    ``(ok, c', G' before the zero columns are dropped (the chord's), G')``; ``ok`` False where
    the reference would raise (a non-finite interval argument): the caller runs the reference."""
    X, Y, PSI, V, A, B = 0, 1, 2, 3, 4, 5
    p0 = G.shape[1]
    x, y, psi, v, a, b = c[0], c[1], c[2], c[3], c[4], c[5]
    th = psi + b
    cth, sth = math.cos(th), math.sin(th)
    sb, cb = math.sin(b), math.cos(b)
    t = np.empty(p0)
    r = np.empty(6)
    if f_order:
        for i in range(6):
            r[i] = 0.0
        for j in range(p0):
            for i in range(6):
                r[i] += abs(G[i, j])
    else:
        for i in range(6):
            for j in range(p0):
                t[j] = abs(G[i, j])
            r[i] = 0.0 + _pairwise(t, 0, p0)
    gth = np.empty(p0)
    for j in range(p0):
        gth[j] = G[PSI, j] + G[B, j]
    rth = _abs_sum(gth)
    rv, rb = r[V], r[B]

    cn = c.copy()
    cn[X] = x + dt * v * cth
    cn[Y] = y + dt * v * sth
    cn[PSI] = psi + dt * v * sb / lr
    cn[V] = v + dt * a
    Gn = np.zeros((6, p0 + 5))
    for i in range(6):
        for j in range(p0):
            Gn[i, j] = G[i, j]
    mvs = -v * sth
    vc = v * cth
    dtl = dt / lr
    vcb = v * cb
    for j in range(p0):
        Gn[X, j] += dt * (mvs * gth[j] + cth * G[V, j])
        Gn[Y, j] += dt * (vc * gth[j] + sth * G[V, j])
        Gn[PSI, j] += dtl * (sb * G[V, j] + vcb * G[B, j])
        Gn[V, j] += dt * G[A, j]

    s_lo, s_hi, ok1 = _isin(th - rth, th + rth)
    c_lo, c_hi, ok2 = _icos(th - rth, th + rth)
    if not (ok1 and ok2):
        return False, cn, Gn, np.empty((0, 6)).T
    v_lo, v_hi = v - rv, v + rv
    P, Q = rv * rth, rth * rth
    t1 = _iabs_max(s_lo, s_hi) * P
    m_lo, m_hi = _imul(v_lo, v_hi, c_lo, c_hi)
    t2a, t2b = _nhq(m_lo, m_hi, Q)
    rx0, rx1 = dt * (t2a - t1), dt * (t2b + t1)
    t1 = _iabs_max(c_lo, c_hi) * P
    n_lo, n_hi = _imul(v_lo, v_hi, s_lo, s_hi)
    t2a, t2b = _nhq(n_lo, n_hi, Q)
    ry0, ry1 = dt * (t2a - t1), dt * (t2b + t1)
    R3 = rth * Q
    cub_x = 0.5 * _iabs_max(c_lo, c_hi) * rv * Q + _iabs_max(n_lo, n_hi) * R3 / 6.0
    qx0, qx1 = _nhq(v * cth, v * cth, Q)
    rx20 = dt * (qx0 - abs(sth) * P - cub_x)
    rx21 = dt * (qx1 + abs(sth) * P + cub_x)
    cub_y = 0.5 * _iabs_max(s_lo, s_hi) * rv * Q + _iabs_max(m_lo, m_hi) * R3 / 6.0
    qy0, qy1 = _nhq(v * sth, v * sth, Q)
    ry20 = dt * (qy0 - abs(cth) * P - cub_y)
    ry21 = dt * (qy1 + abs(cth) * P + cub_y)
    rx0, rx1 = _pmax(rx0, rx20), _pmin(rx1, rx21)
    ry0, ry1 = _pmax(ry0, ry20), _pmin(ry1, ry21)
    cb_lo, cb_hi, ok3 = _icos(b - rb, b + rb)
    sb_lo, sb_hi, ok4 = _isin(b - rb, b + rb)
    if not (ok3 and ok4):
        return False, cn, Gn, np.empty((0, 6)).T
    t1 = _iabs_max(cb_lo, cb_hi) * rv * rb
    w_lo, w_hi = _imul(v_lo, v_hi, sb_lo, sb_hi)
    t2a, t2b = _nhq(w_lo, w_hi, rb * rb)
    k = dt / lr
    rp0, rp1 = k * (t2a - t1), k * (t2b + t1)
    sat_mid, sat_rad = _saturation(c, G, cn, Gn, r, dt, vmin, vmax, f_order)
    if sat_mid != 0.0 or sat_rad != 0.0:
        cn[A] += sat_mid
        cn[V] += dt * sat_mid
        Gn[A, p0 + 4] = sat_rad
        Gn[V, p0 + 4] = dt * sat_rad
    # _add_remainders
    if rem_scale != 1.0:
        rx0, rx1 = rem_scale * rx0, rem_scale * rx1
        ry0, ry1 = rem_scale * ry0, rem_scale * ry1
        rp0, rp1 = rem_scale * rp0, rem_scale * rp1
    cn[X] += 0.5 * (rx0 + rx1)
    Gn[X, p0 + X] = 0.5 * (rx1 - rx0)
    cn[Y] += 0.5 * (ry0 + ry1)
    Gn[Y, p0 + Y] = 0.5 * (ry1 - ry0)
    cn[PSI] += 0.5 * (rp0 + rp1)
    Gn[PSI, p0 + PSI] = 0.5 * (rp1 - rp0)
    q = p0 + 5
    tn = np.empty(q)
    rn = np.empty(4)
    for i in range(4):
        for j in range(q):
            tn[j] = abs(Gn[i, j])
        rn[i] = 0.0 + _pairwise(tn, 0, q)
    for row in range(4):
        Gn[row, p0 + row] += absm + rel * 1e-3 * (abs(cn[row]) + rn[row])
    # Gn[:, np.any(Gn != 0.0, axis=0)]: numpy returns it in Fortran order (a boolean index on
    # the second axis), and the order decides how the next sub-step and the order reduction sum
    keep = np.zeros(q, dtype=np.bool_)
    nk = 0
    for j in range(q):
        for i in range(6):
            if Gn[i, j] != 0.0:
                keep[j] = True
                nk += 1
                break
    out = np.empty((nk, 6)).T
    s = 0
    for j in range(q):
        if keep[j]:
            for i in range(6):
                out[i, s] = Gn[i, j]
            s += 1
    return True, cn, Gn, out


# ----------------------------------------------------------------------------- a period of the reach


@_jit
def _beta_k(d: float) -> float:
    return math.atan(0.5 * math.tan(d))


@_jit
def _beta_affine_kernel(lo: float, hi: float, smax: float, rel: float, absm: float,
                        dd_max: float) -> tuple[float, float, float]:
    """``reach.solve.substep._beta_affine``, the same operations in the same order."""
    if lo < -smax or hi > smax:
        b_lo = _beta_k(_pmin(_pmax(lo, -smax), smax))
        b_hi = _beta_k(_pmin(_pmax(hi, -smax), smax))
        pad = absm + rel * _pmax(abs(b_lo), abs(b_hi))
        return 0.0, b_lo - pad, b_hi + pad
    width = hi - lo
    if width <= 1e-7:
        mid = 0.5 * (lo + hi)
        m = 2.0 / (1.0 + 3.0 * math.cos(mid) ** 2.0)
        e0 = _beta_k(mid) - m * mid
        pad = dd_max * width * width / 8.0 + absm + rel * abs(e0)
        return m, e0 - pad, e0 + pad
    m = (_beta_k(hi) - _beta_k(lo)) / width
    e_lo = _beta_k(lo) - m * lo
    e_hi = _beta_k(hi) - m * hi
    e_min = _pmin(e_lo, e_hi)
    e_max = _pmax(e_lo, e_hi)
    a_max = _pmax(abs(e_lo), abs(e_hi))
    q = (2.0 / m - 1.0) / 3.0
    if 0.0 <= q <= 1.0:
        d0 = math.acos(math.sqrt(q))
        for d in (d0, -d0):
            if lo < d < hi:
                e = _beta_k(d) - m * d
                e_min = _pmin(e_min, e)
                e_max = _pmax(e_max, e)
                a_max = _pmax(a_max, abs(e))
    pad = absm + rel * a_max
    return m, e_min - pad, e_max + pad


@_jit
def _drop_zero_columns_f(Gn: Any) -> Any:
    """``Gn[:, np.any(Gn != 0.0, axis=0)]`` in numpy's (Fortran) order."""
    n, q = Gn.shape
    keep = np.zeros(q, dtype=np.bool_)
    nk = 0
    for j in range(q):
        for i in range(n):
            if Gn[i, j] != 0.0:
                keep[j] = True
                nk += 1
                break
    out = np.empty((nk, n)).T
    s = 0
    for j in range(q):
        if keep[j]:
            for i in range(n):
                out[i, s] = Gn[i, j]
            s += 1
    return out


@_jit
def _augment_kernel(c4: Any, G4: Any, uc: Any, uG: Any, shared: int, smax: float, rel: float, absm: float,
                    dd_max: float) -> tuple[Any, Any]:
    """``reach.solve.substep._augment``: the 6-D set at a period start (``G`` in Fortran order,
    numpy's order for the boolean column index it ends with)."""
    p = G4.shape[1]
    q = uG.shape[1] - shared
    c = np.empty(6)
    for i in range(4):
        c[i] = c4[i]
    G = np.zeros((6, p + q + 1))
    for i in range(4):
        for j in range(p):
            G[i, j] = G4[i, j]
    c[4] = uc[0]
    c[5] = uc[1]
    if shared:
        for j in range(shared):
            G[4, j] = uG[0, j]
            G[5, j] = uG[1, j]
    for j in range(q):
        G[4, p + j] = uG[0, shared + j]
        G[5, p + j] = uG[1, shared + j]
    row = np.empty(p + q + 1)
    for j in range(p + q + 1):
        row[j] = abs(G[5, j])
    rd = 0.0 + _pairwise(row, 0, p + q + 1)
    m, e_lo, e_hi = _beta_affine_kernel(c[5] - rd, c[5] + rd, smax, rel, absm, dd_max)
    c[5] = m * c[5] + 0.5 * (e_lo + e_hi)
    for j in range(p + q + 1):
        G[5, j] *= m
    G[5, p + q] = 0.5 * (e_hi - e_lo)
    return c, _drop_zero_columns_f(G)


@_jit
def _reduce_f_kernel(G: Any, order: float, slack: int) -> Any:
    """``reach.solve.merge._reduce_raw`` of a Fortran-ordered ``G`` (the layout of a sub-step's
    result): the column sums of ``|G|`` over its contiguous columns, the box of the rest summed
    one column after the other (numpy's order for a Fortran-ordered ``sum(axis=1)``), the kept
    columns chosen by a stable sort of the scores (ties by index) in their original order."""
    n, p = G.shape
    target = int(order * n)
    if p <= target:
        return G
    keep = max(target - n - slack, 0)
    score = np.empty(p)
    for j in range(p):
        s = 0.0
        mx = abs(G[0, j])
        for i in range(n):
            a = abs(G[i, j])
            s += a
            if a > mx:
                mx = a
        score[j] = s - mx
    neg = np.empty(p)
    for j in range(p):
        neg[j] = -score[j]
    order_idx = np.argsort(neg, kind="mergesort")
    chosen = np.sort(order_idx[:keep])
    mask = np.ones(p, dtype=np.bool_)
    for k in range(keep):
        mask[chosen[k]] = False
    box = np.zeros(n)
    first = True
    for j in range(p):
        if mask[j]:
            if first:
                for i in range(n):
                    box[i] = abs(G[i, j])
                first = False
            else:
                for i in range(n):
                    box[i] += abs(G[i, j])
    out = np.zeros((n, keep + n))
    for k in range(keep):
        for i in range(n):
            out[i, k] = G[i, chosen[k]]
    for i in range(n):
        out[i, keep + i] = box[i]
    return _drop_zero_columns_f(out)


@_jit
def _period_into(c4: Any, G4: Any, uc: Any, uG: Any, shared: int, n_sub: int, dt: float, lr: float, vmin: float,
                 vmax: float, smax: float, rel: float, absm: float, rem_scale: float, dd_max: float, order: float,
                 slack: int, at: int, chords: bool, cin: Any, Gin: Any, pin: Any, cns: Any, Gfull: Any, Gout: Any,
                 pout: Any) -> tuple[bool, Any, Any]:
    """One policy period of ``reach.solve.bicycle_reach.reach_bicycle`` (Euler) written into the
    padded arrays from row ``at``: the input's augmentation, then ``n_sub`` sub-steps, each
    reduced to ``order`` with ``slack``; the reduced sets ``Gout[k, :, :pout[k]]`` and centres
    ``cns[k]``, and with ``chords`` the sub-steps' inputs ``(cin, Gin[k, :, :pin[k]])`` and
    un-dropped results ``Gfull[k, :, :pin[k] + 5]`` (the chord data). Returns ``(ok, c, G)``
    of the last sub-step (6-D; ``G`` Fortran-ordered); ``ok`` False where a sub-step's kernel
    declines (the caller runs the period in Python) or a set is not finite."""
    c, G = _augment_kernel(c4, G4, uc, uG, shared, smax, rel, absm, dd_max)
    for k in range(n_sub):
        p0 = G.shape[1]
        for i in range(6):
            if not math.isfinite(c[i]):
                return False, c, G
            for j in range(p0):
                if not math.isfinite(G[i, j]):
                    return False, c, G
        ok, cn, Gf, Gn = _euler_substep_kernel(c, G, dt, lr, vmin, vmax, rel, absm, rem_scale, True)
        if not ok:
            return False, c, G
        for i in range(6):
            for j in range(Gn.shape[1]):
                if not math.isfinite(Gn[i, j]):
                    return False, c, G
        Gr = _reduce_f_kernel(Gn, order, slack)
        r = at + k
        pin[r] = p0
        pr = Gr.shape[1]
        pout[r] = pr
        for i in range(6):
            cns[r, i] = cn[i]
            for j in range(pr):
                Gout[r, i, j] = Gr[i, j]
        if chords:
            for i in range(6):
                cin[r, i] = c[i]
                for j in range(p0):
                    Gin[r, i, j] = G[i, j]
                for j in range(p0 + 5):
                    Gfull[r, i, j] = Gf[i, j]
        c, G = cn, Gr
    return True, c, G


@_jit
def _period_kernel(c4: Any, G4: Any, uc: Any, uG: Any, shared: int, n_sub: int, dt: float, lr: float, vmin: float,
                   vmax: float, smax: float, rel: float, absm: float, rem_scale: float, dd_max: float,
                   order: float, slack: int) -> tuple[bool, Any, Any, Any, Any, Any, Any, Any, Any, Any, Any]:
    """One policy period (:func:`_period_into`) into fresh arrays, chords included: returns
    ``(ok, c, G, cin, Gin, pin, cn, Gfull, Gout, pout, _)``."""
    width = G4.shape[1] + uG.shape[1] + 1 + 5 * n_sub + 6
    cin = np.zeros((n_sub, 6))
    Gin = np.zeros((n_sub, 6, width))
    pin = np.zeros(n_sub, dtype=np.int64)
    cns = np.zeros((n_sub, 6))
    Gfull = np.zeros((n_sub, 6, width + 5))
    Gout = np.zeros((n_sub, 6, width))
    pout = np.zeros(n_sub, dtype=np.int64)
    ok, c, G = _period_into(c4, G4, uc, uG, shared, n_sub, dt, lr, vmin, vmax, smax, rel, absm, rem_scale, dd_max,
                            order, slack, 0, True, cin, Gin, pin, cns, Gfull, Gout, pout)
    return ok, c, G, cin, Gin, pin, cns, Gfull, Gout, pout, np.zeros(0)


@_jit
def _brake_heading_kernel(c: Any, G: Any, brake: float, k_psi: float, period: float) -> tuple[Any, Any]:
    """``reach.solve.laws.brake_heading_input``, the same operations in the same order."""
    p = G.shape[1]
    row = np.empty(p)
    for j in range(p):
        row[j] = abs(G[3, j])
    rv = 0.0 + _pairwise(row, 0, p)
    v_lo, v_hi = c[3] - rv, c[3] + rv
    knee = brake * period
    cu = np.zeros(2)
    Gu = np.zeros((2, p + 1))
    if v_hi <= knee:
        cu[0] = -c[3] / period
        for j in range(p):
            Gu[0, j] = -G[3, j] / period
    elif v_lo >= knee:
        cu[0] = -brake
    else:
        lam = (brake - v_lo / period) / (v_hi - v_lo)
        mu = v_lo / period - lam * v_lo
        dev = brake - (lam * knee + mu)
        dev = dev + 1e-12 * (1.0 + abs(dev) + brake)
        cu[0] = -(lam * c[3] + mu) - 0.5 * dev
        for j in range(p):
            Gu[0, j] = -lam * G[3, j]
        Gu[0, p] = 0.5 * dev
    cu[1] = -k_psi * c[2]
    for j in range(p):
        Gu[1, j] = -k_psi * G[2, j]
    return cu, Gu


@_jit
def _flowpipe_kernel(c4: Any, G4: Any, has_first: bool, fc: Any, fG: Any, n_periods: int, n_sub: int, dt: float,
                     lr: float, vmin: float, vmax: float, smax: float, rel: float, absm: float, rem_scale: float,
                     dd_max: float, order: float, slack: int, brake: float, k_psi: float, period: float,
                     chords: bool) -> tuple[bool, Any, Any, Any, Any, Any, Any, Any, Any]:
    """A whole flowpipe of ``reach_bicycle`` under :class:`reach.solve.laws.BrakeHeadingLaw`
    (Euler): period 0's input ``(fc, fG)`` when ``has_first`` (independent of the state), the
    law of each period's start set after (shared with it), each period by :func:`_period_into`.
    Returns ``(ok, cin, Gin, pin, cn, Gfull, Gout, pout, G)`` over all ``n_periods * n_sub``
    sub-steps, padded as :func:`_period_into`'s (the chord arrays empty unless ``chords``),
    and the final 4-D ``G``."""
    N = n_periods * n_sub
    width = max(G4.shape[1] + max(fG.shape[1], 1) + 1, int(order * 6)) + 5 * n_sub + 6
    cns = np.empty((N, 6))
    Gout = np.empty((N, 6, width))
    pin = np.zeros(N, dtype=np.int64)
    pout = np.zeros(N, dtype=np.int64)
    if chords:
        cin = np.empty((N, 6))
        Gin = np.empty((N, 6, width))
        Gfull = np.empty((N, 6, width + 5))
    else:
        cin = np.empty((0, 6))
        Gin = np.empty((0, 6, width))
        Gfull = np.empty((0, 6, width + 5))
    cc = c4.copy()
    GG = np.ascontiguousarray(G4)
    for k in range(n_periods):
        if k == 0 and has_first:
            ok, c, G = _period_into(cc, GG, fc, fG, 0, n_sub, dt, lr, vmin, vmax, smax, rel, absm, rem_scale,
                                    dd_max, order, slack, 0, chords, cin, Gin, pin, cns, Gfull, Gout, pout)
        else:
            uc, uG = _brake_heading_kernel(cc, GG, brake, k_psi, period)
            ok, c, G = _period_into(cc, GG, uc, uG, GG.shape[1], n_sub, dt, lr, vmin, vmax, smax, rel, absm,
                                    rem_scale, dd_max, order, slack, k * n_sub, chords, cin, Gin, pin, cns, Gfull,
                                    Gout, pout)
        if not ok:
            return False, cin, Gin, pin, cns, Gfull, Gout, pout, GG
        # the next period's start set: G[:4] without its zero columns
        for i in range(4):
            cc[i] = c[i]
        GG = np.ascontiguousarray(_drop_zero_columns_f(np.ascontiguousarray(G[:4])))
    return True, cin, Gin, pin, cns, Gfull, Gout, pout, GG


# ----------------------------------------------------------------------------- switch


def enabled() -> bool:
    """Whether the compiled kernels run (the reference otherwise)."""
    return euler_substep is not None


def set_enabled(on: bool) -> bool:
    """Turn the compiled path on (compiling it if needed; it stays off when numba is missing,
    a kernel fails to compile or :func:`self_check` disagrees) or off; returns whether it is on."""
    global euler_substep
    if not on:
        euler_substep = None
        return False
    if not warm_up():
        euler_substep = None
        return False
    euler_substep = globals()["_euler_substep_kernel"]
    return True


def _sample_substeps() -> list[tuple[np.ndarray, np.ndarray, float]]:
    """A few sub-steps covering the kernel's branches (inside, beyond each limit, straddling
    each and both limits), for :func:`self_check`."""
    rng = np.random.default_rng(20240530)
    out = []
    for v, rv, a in ((10.0, 0.5, 1.0), (21.0, 0.3, 2.0), (-0.5, 0.2, -3.0), (19.8, 0.5, 3.0),
                     (0.2, 0.5, -4.0), (10.0, 15.0, 0.5), (0.0, 0.0, -5.0)):
        for p in (3, 9, 17):
            G = rng.normal(0.0, 0.05, (6, p))
            G[3] = rng.normal(0.0, rv / p, p)
            c = np.array([rng.normal(0, 10), rng.normal(4, 1), rng.normal(0, 0.05), v, a, rng.normal(0, 0.02)])
            out.append((c, G, 0.1))
            out.append((c, np.asfortranarray(G), 0.1))  # the layout of G[:, mask]
    return out


def self_check() -> bool:
    """Whether the compiled Euler sub-step equals the reference bit for bit on
    :func:`_sample_substeps` (BLAS's ``ddot`` and the math library included)."""
    from reach.bicycle.params import BicycleParams
    from reach.solve import substep

    prm = BicycleParams.table2(min_speed_mps=0.0, max_speed_mps=20.0)
    for c, G, dt in _sample_substeps():
        cn, Gn, ch = substep._euler_substep_reference(c, G, dt, prm)
        ok, kc, kfull, kG = globals()["_euler_substep_kernel"](
            c, G, dt, prm.lr_m, prm.min_speed_mps, prm.max_speed_mps, substep._REL_MARGIN, substep._ABS_MARGIN, 1.0,
            not G.flags.c_contiguous)
        if not ok or kG.shape != Gn.shape or kfull.shape != ch[3].shape:
            return False
        if not (np.array_equal(kc, cn) and np.array_equal(kG, Gn) and np.array_equal(kfull, ch[3])):
            return False
    return _self_check_period() and _self_check_law() and _self_check_flowpipe()


def warm_up() -> bool:
    """Compile (or load from numba's cache) every kernel once per process and check them
    (:func:`self_check`); returns whether the compiled path can run. Records the seconds of the
    first call in :data:`COMPILE_S`."""
    global COMPILE_S
    if _STATE["ok"] is not None:
        return bool(_STATE["ok"])
    if not AVAILABLE:
        _STATE["ok"] = False
        return False
    t0 = time.perf_counter()
    try:
        _compile_all()
        ok = self_check()
    except Exception:  # a kernel that does not compile here: the reference runs
        ok = False
    if ok:  # the others' prediction's kernels, behind the same switch (their own check)
        from reach.solve import predict_kernels

        predict_kernels.warm_up()
    COMPILE_S = time.perf_counter() - t0
    _STATE["ok"] = ok
    return ok


def activate_default() -> None:
    """The default path at import: compiled unless ``SIMPLEX_DRIVE_COMPILED=0`` (lazy: the
    dispatch compiles on its first use through :func:`_lazy_euler`)."""
    global euler_substep
    euler_substep = _lazy_euler if (_WANTED and AVAILABLE) else None


def ensure_compiled() -> bool:
    """Pay the compile (or cache load) now if the compiled path is on and not yet compiled
    (the :class:`rta.certify.Certifier` calls it at construction, so that no decision compiles);
    returns whether the compiled path is on."""
    if euler_substep is _lazy_euler:
        set_enabled(True)
    return enabled()


def period_kernel() -> Any:
    """The compiled policy period of the reach (:func:`_period_kernel`) while the compiled path
    is on (compiling it on first use), else None: the caller runs the period in Python."""
    if euler_substep is None:
        return None
    if euler_substep is _lazy_euler and not set_enabled(True):
        return None
    return globals()["_period_kernel"]


def flowpipe_kernel() -> Any:
    """The compiled flowpipe under ``reach.solve.laws.BrakeHeadingLaw`` (:func:`_flowpipe_kernel`)
    while the compiled path is on, else None."""
    return None if period_kernel() is None else globals()["_flowpipe_kernel"]


def _period_reference(c4: np.ndarray, G4: np.ndarray, u: Any, shared: int, n_sub: int, dt: float, prm: Any,
                      order: float) -> list[tuple[np.ndarray, np.ndarray]]:
    """One period as ``reach_bicycle`` runs it in Python: ``(c, G)`` after each sub-step."""
    from reach.solve import substep
    from reach.solve.merge import _reduce_raw

    c, G = substep._augment(c4, G4, u, shared, prm)
    out = []
    for _ in range(n_sub):
        c, G, _ch = substep._euler_substep_reference(c, G, dt, prm)
        G = _reduce_raw(c, G, order, slack=8)
        out.append((c, G))
    return out


def _self_check_period() -> bool:
    """Whether the compiled period equals the Python one on a few periods (inputs inside, at
    and beyond the steering limit; sets that need the order reduction)."""
    from reach.bicycle.params import BicycleParams
    from reach.sets.zonotope import Zonotope
    from reach.solve import substep

    prm = BicycleParams.table2(min_speed_mps=0.0, max_speed_mps=20.0)
    rng = np.random.default_rng(20261220)
    k = globals()["_period_kernel"]
    for p, d, sd in ((4, 0.0, 0.01), (14, 0.1, 0.05), (30, 0.5, 0.2), (9, -0.7, 0.3), (40, 0.0, 1e-9)):
        G4 = rng.normal(0.0, 0.05, (4, p))
        c4 = np.array([rng.normal(0, 10), rng.normal(4, 1), rng.normal(0, 0.05), 12.0])
        for shared in (0, p):
            Gu = np.zeros((2, shared + 2))
            Gu[:, :shared] = rng.normal(0.0, 0.02, (2, shared))
            Gu[:, shared:] = np.diag([0.5, sd])
            u = Zonotope(np.array([-2.0, d]), Gu)
            ref = _period_reference(c4, G4, u, shared, 5, 0.1, prm, 6.0)
            got = k(c4, G4, u.center, u.generators, shared, 5, 0.1, prm.lr_m, prm.min_speed_mps, prm.max_speed_mps,
                    prm.steering_max_rad, substep._REL_MARGIN, substep._ABS_MARGIN, 1.0, substep._BETA_DD_MAX, 6.0, 8)
            if not got[0]:
                return False
            for j, (rc, rG) in enumerate(ref):
                if not (np.array_equal(got[6][j], rc) and np.array_equal(got[8][j, :, :got[9][j]], rG)):
                    return False
    return True


def _self_check_law() -> bool:
    """Whether the compiled braking law equals ``reach.solve.laws.brake_heading_input`` (all
    three speed cases: under, over and straddling the knee)."""
    from reach.solve.laws import brake_heading_input

    rng = np.random.default_rng(7)
    k = globals()["_brake_heading_kernel"]
    for v, rv in ((1.0, 0.2), (12.0, 0.3), (2.5, 0.4), (0.0, 0.0), (2.5, 0.0)):
        for p in (0, 3, 20):
            G = rng.normal(0.0, 0.05, (4, p))
            if p:
                G[3] = rng.normal(0.0, rv / p, p)
            c = np.array([1.0, 4.0, 0.02, v])
            rc, rG = brake_heading_input(c, G, 5.0, 0.8, 0.5)
            kc, kG = k(c, G, 5.0, 0.8, 0.5)
            if rc.tobytes() != kc.tobytes() or rG.tobytes() != kG.tobytes():
                return False
    return True


def _self_check_flowpipe() -> bool:
    """Whether a compiled backup flowpipe (:func:`_flowpipe_kernel`) equals the Python loop
    of ``reach_bicycle`` under the same law (with and without a first-period input): also
    compiles it here, so that no decision does."""
    from reach.bicycle.params import BicycleParams
    from reach.sets.zonotope import Interval
    from reach.solve import bicycle_reach
    from reach.solve.laws import BrakeHeadingLaw

    prm = BicycleParams.table2(min_speed_mps=0.0, max_speed_mps=20.0)
    S0 = Interval.from_center_radius([3.0, 4.0, 0.01, 14.0], [0.2, 0.2, 0.01, 0.3])
    for first in (None, Interval([1.0, 0.02], [1.0, 0.02])):
        law = BrakeHeadingLaw(5.0, 0.8, 0.5, first)
        fast = bicycle_reach._law_flowpipe(np.array(S0.center), np.array(S0.generators), law, 5, 5, 0.1, prm, 6.0,
                                           kernel=globals()["_flowpipe_kernel"], chords=True)
        if fast is None:
            return False
        global euler_substep
        was, euler_substep = euler_substep, None
        try:
            ref = bicycle_reach.reach_bicycle(S0, law, 5, params=prm, order=6.0).step_sets[1:]
        finally:
            euler_substep = was
        for (c, G), z in zip(fast[0], ref, strict=True):
            if c.tobytes() != z.center.tobytes() or G.tobytes() != z.generators.tobytes():
                return False
    return True


def _lazy_euler(*args: Any) -> Any:
    """The first compiled call: warm up, then dispatch to the kernel (or switch off)."""
    global euler_substep
    if set_enabled(True):
        return euler_substep(*args)
    return (False, None, None, None)


activate_default()
