"""Sound reachability of highway-env's kinematic bicycle: ``reach_bicycle``.

Semantics (what a returned set must contain):

* ``integration="euler"``: every run of ``Vehicle.step(dt)`` with ``dt = policy_period_s /
  substeps``, the input held over each policy period and equal to *some* value of that
  period's input set (values of different periods independent), from *any* initial state in
  ``initial``. ``step_sets[j]`` contains the state after ``j`` sub-steps (``j = 0`` is the
  initial set). ``interval_sets[j]`` contains every point of the segment between the states
  after ``j`` and ``j + 1`` sub-steps (the discrete model's motion, interpolated linearly).
* ``integration="continuous"``: every solution of the ODE ``x' = v cos(psi + beta),
  y' = v sin(psi + beta), psi' = v sin(beta) / (L/2), v' = a`` with the input held over each
  period (no speed clamp: the clamp is the simulator's, not the vehicle's).
  ``interval_sets[j]`` contains the trajectory over the whole time interval
  ``[t_j, t_{j+1}]``.

Method (conservative linearization, CORA's 'lin' [1]): the state is augmented with the held
input, ``z = (x, y, psi, v, a, beta)`` with ``beta = arctan(tan(delta) / 2)`` (steering
saturated first). Each sub-step map ``F`` is linearized at the center of the zonotope and the
Lagrange remainder ``1/2 dz^T H(xi) dz`` is bounded by interval arithmetic on the closed-form
second derivatives over the set's interval hull (Taylor's theorem, Eq. 3.7 of [1]); the
remainder box is added as new generators. Generators are order-reduced (Girard [2]).

The speed saturation of ``Vehicle.clip_actions`` is discontinuous at the limit: where the
speed set straddles a limit, the correction term ``-dt max(0, a - (v_max - v))`` is enclosed
by its interval over the part of the set beyond the limit together with 0 (both branches);
where the whole set lies beyond a limit, the ReLU is enclosed by its DeepZ relaxation [3].

For ``continuous`` each sub-step of length ``h`` uses the midpoint-quadrature map (heading
and speed exactly, position by the midpoint rule) plus the quadrature error
``h^3 / 24 * sup |g''|`` bounded over the step; interval sets add the deviation of the curve
from its chord, ``h^2 / 8 * sup |z''|``.

References:
    [1] M. Althoff, O. Stursberg, M. Buss, "Reachability analysis of nonlinear systems with
        uncertain parameters using conservative linearization", CDC 2008.
    [2] A. Girard, "Reachability of uncertain linear systems using zonotopes", HSCC 2005.
    [3] G. Singh et al., "Fast and effective robustness certification" (DeepZ), NeurIPS 2018.
"""

from __future__ import annotations

import inspect
import itertools
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any, Union

import numpy as np

from reach._validate import check_option, check_positive_float, check_positive_int
from reach.bicycle.params import BicycleParams
from reach.errors import InvalidInputError, ShapeError
from reach.interval_arith import iabs_max, iadd, icos, imul, iscale, isin
from reach.sets.zonotope import Interval, Zonotope

__all__ = ["reach_bicycle", "Flowpipe", "CorrelatedInputSet", "INTEGRATIONS"]

INTEGRATIONS = ("euler", "continuous")
X, Y, PSI, V, A, B = range(6)
_BETA_DD_MAX = 2.2  # max |d^2/d delta^2 arctan(tan(delta)/2)| on (-pi/2, pi/2) is 2.131
_REL_MARGIN = 1e-9
_ABS_MARGIN = 1e-12
# Scale of the Lagrange remainder. 1.0 is the sound method; the test-suite's canary (and the
# mutation check) set it to 0.0 to show that the soundness tests catch its absence.
_REMAINDER_SCALE = 1.0
_TEMPLATE_GENERATORS = 3  # dominant generators of the middle piece in the merge template


@dataclass(frozen=True)
class CorrelatedInputSet:
    """An input set that shares generators with the state set it was computed from.

    A closed-loop ``inputs`` callable receives the 4-D state set (``p`` generators) at the
    start of a period and may return this wrapper: the first ``shared`` generator columns of
    ``set`` multiply the *same* factors as the state set's ``p`` generators (so ``shared``
    must equal ``p``), the remaining columns are the input's own. A plain set returned
    instead is taken as independent of the state.
    """

    set: Zonotope
    shared: int


InputSpec = Union[
    Zonotope,
    Sequence[Zonotope],
    Callable[[int, Zonotope], Union[Zonotope, CorrelatedInputSet]],
    Callable[[Zonotope], Union[Zonotope, CorrelatedInputSet]],
]


def _period_aware(f: Callable[..., Any]) -> Callable[[int, Zonotope], Any]:
    """``f`` as a ``(period, state_set)`` callable: a callable that takes two positional
    arguments gets the period index; a one-argument one (the older protocol) only the set."""
    try:
        params = list(inspect.signature(f).parameters.values())
    except (TypeError, ValueError):  # a builtin without a signature: the older protocol
        return lambda k, S: f(S)
    required = [p for p in params if p.kind in (p.POSITIONAL_ONLY, p.POSITIONAL_OR_KEYWORD) and p.default is p.empty]
    if any(p.kind is p.VAR_POSITIONAL for p in params) or len(required) >= 2:
        return f
    return lambda k, S: f(S)


@dataclass(frozen=True)
class Flowpipe:
    """The result of :func:`reach_bicycle`.

    Attributes:
        step_sets: ``periods * substeps + 1`` zonotopes over (x_m, y_m, heading_rad,
            speed_mps): the state at every sub-step, the initial set first.
        interval_sets: ``periods * substeps`` zonotopes, each enclosing the motion between
            two consecutive sub-steps (see the module docstring for the semantics);
            computed (and order-reduced) on first access.
        times_s: the time of each step set, shape ``(periods * substeps + 1,)``.
        policy_period_s, substeps, integration, params: the problem it solves.
        pieces: how many input-split runs were merged into each set (1 without splitting).
        piece_sets: with input splitting, the step sets of every run before the merge
            (``piece_sets[j]`` the sets of sub-step ``j``, one per run): their union is a
            (non-convex) enclosure at least as tight as the merged ``step_sets[j]``.
    """

    step_sets: list[Zonotope]
    times_s: np.ndarray
    policy_period_s: float
    substeps: int
    integration: str
    params: BicycleParams
    pieces: int = 1
    piece_sets: list[list[Zonotope]] | None = field(default=None, repr=False, compare=False)
    _interval_builder: Callable[[], list[Zonotope]] | None = field(default=None, repr=False, compare=False)
    _interval_cache: list[list[Zonotope]] = field(default_factory=list, repr=False, compare=False)

    @property
    def interval_sets(self) -> list[Zonotope]:
        """Enclosures of the motion between consecutive sub-steps (lazily computed)."""
        if not self._interval_cache:
            built = self._interval_builder() if self._interval_builder is not None else []
            self._interval_cache.append(built)
        return self._interval_cache[0]

    @property
    def dt_s(self) -> float:
        """The simulation step ``policy_period_s / substeps``."""
        return self.policy_period_s / self.substeps

    @property
    def final_set(self) -> Zonotope:
        """The set at the last sub-step."""
        return self.step_sets[-1]


# ---------------------------------------------------------------------------------------
# steering -> slip angle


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


def _as_input_set(value: Any, where: str) -> Zonotope:
    if not isinstance(value, Zonotope):
        raise InvalidInputError(
            f"{where}: expected an input set (reach.Zonotope or reach.Interval over "
            f"(accel_mps2, steering_rad)), got {type(value).__name__}"
        )
    if value.dim != 2:
        raise ShapeError(f"{where}: expected a 2-D input set, got dimension {value.dim}")
    return value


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
    # straddling a limit: both branches (s = 0 within the limits, s = relu(z) beyond); the
    # largest s is the largest z over the states of the set that are beyond the limit — a
    # linear program over the factors with one constraint, solved exactly
    lo = 0.0
    hi = 0.0
    if v_hi > vmax:
        zmax = _max_linear_given(c[A] + c[V] - vmax, G[A] + G[V], -G[V], c[V] - vmax)
        lo = -max(0.0, min(zmax, a_hi + v_hi - vmax))
    if v_lo < vmin:
        zmax = _max_linear_given(vmin - c[V] - c[A], -(G[A] + G[V]), G[V], vmin - c[V])
        hi = max(0.0, min(zmax, vmin - v_lo - a_lo))
    return 0.5 * (lo + hi), 0.5 * (hi - lo)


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


def _euler_substep(
    c: np.ndarray, G: np.ndarray, dt: float, params: BicycleParams
) -> tuple[np.ndarray, np.ndarray, tuple[Any, ...]]:
    """One ``Vehicle.step(dt)`` on the zonotope (c, G); returns ``(c', G', chord)``, where
    ``_chord_set(chord)`` encloses the segments between every state and its successor."""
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
    if _REMAINDER_SCALE != 1.0:
        rx, ry, rpsi = ((_REMAINDER_SCALE * lo, _REMAINDER_SCALE * hi) for lo, hi in (rx, ry, rpsi))

    for row, (lo, hi) in ((X, rx), (Y, ry), (PSI, rpsi)):
        cn[row] += 0.5 * (lo + hi)
        Gn[row, p0 + row] = 0.5 * (hi - lo)
    # rounding margin on every state row (axis-aligned columns only)
    rn = np.abs(Gn).sum(axis=1)
    for row in (X, Y, PSI, V):
        Gn[row, p0 + row] += _ABS_MARGIN + _REL_MARGIN * 1e-3 * (abs(cn[row]) + rn[row])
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

    def hess(trig_a: tuple[float, float], uc: tuple[float, float], us: tuple[float, float], sign: float) -> list[list[tuple[float, float]]]:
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

    if _REMAINDER_SCALE != 1.0:
        rx, ry, rpsi = ((_REMAINDER_SCALE * lo, _REMAINDER_SCALE * hi) for lo, hi in (rx, ry, rpsi))
    for row, (lo, hi) in ((X, rx), (Y, ry), (PSI, rpsi)):
        cn[row] += 0.5 * (lo + hi)
        Gn[row, p0 + row] = 0.5 * (hi - lo)
    rn = np.abs(Gn).sum(axis=1)
    for row in (X, Y, PSI, V):
        Gn[row, p0 + row] += _ABS_MARGIN + _REL_MARGIN * 1e-3 * (abs(cn[row]) + rn[row])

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


def _reduce_raw(c: np.ndarray, G: np.ndarray, order: float, slack: int = 0) -> np.ndarray:
    """Girard reduction to at most ``order * n`` generators (over-approximation). With
    ``slack``, a zonotope over the limit is reduced ``slack`` generators further, so that the
    next few sub-steps need no reduction."""
    n, p = G.shape
    target = int(order * n)
    if p <= target:
        return G
    keep = max(target - n - slack, 0)
    absG = np.abs(G)
    score = absG.sum(axis=0) - absG.max(axis=0)
    idx = np.argpartition(-score, keep)[:keep] if keep < p else np.arange(p)
    mask = np.ones(p, dtype=bool)
    mask[idx] = False
    box = absG[:, mask].sum(axis=1)
    out = np.hstack([G[:, idx], np.diag(box)])
    return out[:, np.any(out != 0.0, axis=0)]


def _facet_normals(D: np.ndarray) -> np.ndarray:
    """Unit normals orthogonal to every (n-1)-subset of the columns of ``D`` (both signs)."""
    n, m = D.shape
    combos = np.array(list(itertools.combinations(range(m), n - 1)), dtype=np.intp)
    sub = np.moveaxis(D[:, combos], 1, 0)  # (k, n, n-1)
    N = np.empty((combos.shape[0], n))
    rows = np.arange(n)
    for i in range(n):
        N[:, i] = ((-1) ** i) * np.linalg.det(sub[:, rows != i, :])
    norms = np.linalg.norm(N, axis=1)
    N = N[norms > 1e-9 * max(norms.max(initial=0.0), 1e-300)]
    N = N / np.linalg.norm(N, axis=1, keepdims=True)
    return np.vstack([N, -N])


def _merge_template(pieces: list[tuple[np.ndarray, np.ndarray]], order: float) -> tuple[np.ndarray, np.ndarray]:
    """Enclose the union of zonotopes by one zonotope with template generator directions.

    Template ``D``: the axes, the chords of the pieces' centres (ordered along their
    principal axis), planar (x, y) directions and the dominant generators of the middle
    piece. For fixed ``D`` the facet normals of ``c + D diag(s) b`` do not depend on ``s``,
    so containment of every piece is exactly ``rho_i(f) <= f.c + sum_j s_j |f.d_j|`` for every
    facet normal ``f``: linear in ``(c, s >= 0)``. Two linear programs:

    1. minimise ``t``, the largest ratio of the set's width to the union's width over a fixed
       set of directions (coordinates scaled by the union's interval hull);
    2. minimise the summed (x, y) extent with the ratio held within 2 % of ``t*``.

    Sound whatever the solver returns: the scales are then raised until every facet
    constraint holds with its computed slack; if both LPs fail, the union's interval hull.
    """
    from scipy.optimize import linprog

    C = np.array([p[0] for p in pieces])
    n = C.shape[1]
    lo = np.min([c - np.abs(G).sum(axis=1) for c, G in pieces], axis=0)
    hi = np.max([c + np.abs(G).sum(axis=1) for c, G in pieces], axis=0)
    scale = np.maximum(0.5 * (hi - lo), 1e-9)
    dirs = [np.eye(n)[i] * scale[i] for i in range(n)]
    Cs = (C - C.mean(axis=0)) / scale
    if len(pieces) > 1 and np.linalg.norm(Cs) > 0:
        _, _, vt = np.linalg.svd(Cs, full_matrices=False)
        chain = C[np.argsort(Cs @ vt[0])]
        k = max(1, (len(chain) - 1) // 8)
        knots = chain[::k]
        if not np.array_equal(knots[-1], chain[-1]):
            knots = np.vstack([knots, chain[-1]])
        dirs += list(np.diff(knots, axis=0))
    if n >= 2:
        for ang in np.linspace(0.0, math.pi, 8, endpoint=False)[1:]:
            d = np.zeros(n)
            d[0], d[1] = math.cos(ang) * scale[0], math.sin(ang) * scale[1]
            dirs.append(d)
    mid = pieces[len(pieces) // 2][1]
    if mid.shape[1]:
        nrm = np.linalg.norm(mid / scale[:, None], axis=0)
        dirs += [mid[:, j] for j in np.argsort(-nrm)[:_TEMPLATE_GENERATORS]]
    Dn = np.array(dirs).T / scale[:, None]
    Dn = Dn[:, np.linalg.norm(Dn, axis=0) > 1e-12]
    Dn = Dn / np.linalg.norm(Dn, axis=0, keepdims=True)
    keep = [0]
    for j in range(1, Dn.shape[1]):  # drop near-duplicate directions
        if np.max(np.abs(Dn[:, keep].T @ Dn[:, j])) < 0.995:
            keep.append(j)
    Dn = Dn[:, keep]
    D = Dn * scale[:, None]
    m = D.shape[1]
    N = _facet_normals(Dn) / scale  # normals in original coordinates
    N = N / np.linalg.norm(N, axis=1, keepdims=True)
    absND = np.abs(N @ D)
    rho = np.max([N @ c + np.abs(N @ G).sum(axis=1) for c, G in pieces], axis=0)
    # width directions (scaled coordinates), deterministic
    rng = np.random.default_rng(12345)
    Q = rng.normal(size=(96, n))
    Q = np.vstack([Q / np.linalg.norm(Q, axis=1, keepdims=True), np.eye(n)]) / scale  # original coords
    wU = np.max([Q @ c + np.abs(Q @ G).sum(axis=1) for c, G in pieces], axis=0) + np.max(
        [-(Q @ c) + np.abs(Q @ G).sum(axis=1) for c, G in pieces], axis=0
    )
    wU = np.maximum(wU, 1e-12)
    absQD = np.abs(Q @ D)  # (q, m)
    # variables (c, s, t); containment: -N c - |N D| s <= -rho ; width: 2 |Q D| s - wU t <= 0
    nv = n + m + 1
    A1 = np.hstack([-N, -absND, np.zeros((N.shape[0], 1))])
    A2 = np.hstack([np.zeros((Q.shape[0], n)), 2.0 * absQD, -wU[:, None]])
    A_ub = np.vstack([A1, A2])
    b_ub = np.concatenate([-rho, np.zeros(Q.shape[0])])
    bounds = [(None, None)] * n + [(0.0, None)] * m + [(0.0, None)]
    cost_t = np.zeros(nv)
    cost_t[-1] = 1.0
    res = linprog(cost_t, A_ub=A_ub, b_ub=b_ub, bounds=bounds, method="highs")
    x = None
    if res.status == 0:
        x = res.x
        cost_xy = np.zeros(nv)
        cost_xy[n : n + m] = np.abs(Dn[0]) + (np.abs(Dn[1]) if n > 1 else 0.0)
        t_cap = np.zeros((1, nv))
        t_cap[0, -1] = 1.0
        res2 = linprog(
            cost_xy,
            A_ub=np.vstack([A_ub, t_cap]),
            b_ub=np.concatenate([b_ub, [1.02 * res.x[-1] + 1e-12]]),
            bounds=bounds,
            method="highs",
        )
        if res2.status == 0:
            x = res2.x
    if x is None:
        c = 0.5 * (lo + hi)
        return c, np.diag(0.5 * (hi - lo) * (1 + _REL_MARGIN) + _ABS_MARGIN)
    c = x[:n]
    sc = np.maximum(x[n : n + m], 0.0)
    slack = N @ c + absND @ sc - rho
    deficit = max(0.0, -float(slack.min()))
    base = float(absND.sum(axis=1).min())
    sc = sc * (1.0 + _REL_MARGIN) + (deficit / base) * (1.0 + 1e-6) + _ABS_MARGIN
    return c, (D * sc[None, :])[:, sc > 0]


# ---------------------------------------------------------------------------------------
# the public entry point


def _split_box(u: Zonotope, splits: tuple[int, int]) -> list[Zonotope]:
    if splits == (1, 1):
        return [u]
    if not isinstance(u, Interval):
        u = u.interval_hull()
    lo, hi = u.lower, u.upper
    ea = np.linspace(lo[0], hi[0], splits[0] + 1)
    ed = np.linspace(lo[1], hi[1], splits[1] + 1)
    return [
        Interval._trusted_bounds(np.array([ea[i], ed[j]]), np.array([ea[i + 1], ed[j + 1]]))
        for i in range(splits[0])
        for j in range(splits[1])
    ]


def reach_bicycle(
    initial: Zonotope,
    inputs: InputSpec,
    periods: int,
    *,
    policy_period_s: float = 0.5,
    substeps: int = 5,
    params: BicycleParams | None = None,
    integration: str = "euler",
    order: float = 8.0,
    input_splits: int | tuple[int, int] = 1,
    max_pieces: int = 4096,
) -> Flowpipe:
    """Over-approximate every state of the bicycle over ``periods`` policy periods.

    Args:
        initial: a 4-D set over (x_m, y_m, heading_rad, speed_mps).
        inputs: one 2-D set over (accel_mps2, steering_rad) used for every period; or a
            sequence of one such set per period; or a callable ``(period, state_set) -> input
            set`` (``period`` counts from 0; a one-argument ``(state_set)`` callable is accepted
            too) evaluated on the 4-D state set at the start of each period (closed loop), which
            may return a :class:`CorrelatedInputSet` to share generators with the state set.
            Within a period the input is one constant value of its set.
        periods: number of policy periods (>= 1).
        policy_period_s: the policy period Δt (> 0).
        substeps: simulation steps per period (>= 1); ``dt = policy_period_s / substeps``.
        params: the vehicle; default :meth:`BicycleParams.highway_env`.
        integration: ``"euler"`` (highway-env's ``Vehicle.step``) or ``"continuous"`` (the ODE).
        order: zonotope order kept after each sub-step (Girard reduction above it).
        input_splits: split every period's input box into ``n`` steering pieces, or
            ``(n_accel, n_steering)`` pieces, run each combination and enclose the union at
            every sub-step (tighter for large input sets; set inputs only).
        max_pieces: refuse a split whose number of runs (pieces per period ** periods)
            exceeds this.

    Returns:
        A :class:`Flowpipe`: sound over-approximations of the states at every sub-step
        (``step_sets``) and of the motion between sub-steps (``interval_sets``).

    Raises:
        InvalidInputError / ShapeError: bad sets, counts or periods.
        UnknownOptionError: an unknown ``integration``.
    """
    where = "reach_bicycle"
    if not isinstance(initial, Zonotope):
        raise InvalidInputError(
            f"{where}: expected initial to be a reach.Zonotope or reach.Interval over "
            f"(x_m, y_m, heading_rad, speed_mps), got {type(initial).__name__}"
        )
    if initial.dim != 4:
        raise ShapeError(f"{where}: expected a 4-D initial set, got dimension {initial.dim}")
    n_periods = check_positive_int(periods, where=where, name="periods")
    n_sub = check_positive_int(substeps, where=where, name="substeps")
    T = check_positive_float(policy_period_s, where=where, name="policy_period_s")
    check_option(integration, INTEGRATIONS, where=where, name="integration")
    if not np.isfinite(order) or order < 2:
        raise InvalidInputError(f"{where}: expected order >= 2, got {order!r}")
    prm = params if params is not None else BicycleParams.highway_env()
    if not isinstance(prm, BicycleParams):
        raise InvalidInputError(f"{where}: expected params a BicycleParams, got {type(prm).__name__}")
    if isinstance(input_splits, (int, np.integer)) and not isinstance(input_splits, bool):
        splits = (1, int(input_splits))
    elif isinstance(input_splits, tuple) and len(input_splits) == 2:
        splits = (int(input_splits[0]), int(input_splits[1]))
    else:
        raise InvalidInputError(
            f"{where}: expected input_splits an int or (n_accel, n_steering), got {input_splits!r}"
        )
    if min(splits) < 1:
        raise InvalidInputError(f"{where}: expected input_splits >= 1, got {input_splits!r}")

    if callable(inputs) and not isinstance(inputs, Zonotope):
        if splits != (1, 1):
            raise InvalidInputError(f"{where}: input_splits needs set inputs, got a callable")
        schedule: list[Any] | Callable[..., Any] = _period_aware(inputs)
    elif isinstance(inputs, Zonotope):
        schedule = [_as_input_set(inputs, f"{where} (inputs)")] * n_periods
    elif isinstance(inputs, Sequence) and not isinstance(inputs, (str, bytes)):
        if len(inputs) != n_periods:
            raise InvalidInputError(
                f"{where}: expected {n_periods} input sets (one per period), got {len(inputs)}"
            )
        schedule = [_as_input_set(u, f"{where} (inputs[{i}])") for i, u in enumerate(inputs)]
    else:
        raise InvalidInputError(
            f"{where}: expected inputs a 2-D set, a sequence of sets or a callable, "
            f"got {type(inputs).__name__}"
        )

    step = _euler_substep if integration == "euler" else _continuous_substep
    dt = T / n_sub
    times = np.arange(n_periods * n_sub + 1) * dt

    runs: list[Any]
    if callable(schedule):
        runs = [None]
    else:
        per_period = [_split_box(u, splits) for u in schedule]
        n_runs = math.prod(len(pp) for pp in per_period)
        if n_runs > max_pieces:
            raise InvalidInputError(
                f"{where}: input_splits={input_splits!r} over {n_periods} periods needs {n_runs} "
                f"runs, more than max_pieces={max_pieces}"
            )
        runs = list(itertools.product(*per_period)) if n_runs > 1 else [tuple(schedule)]

    all_steps: list[list[tuple[np.ndarray, np.ndarray]]] = []
    all_ints: list[list[tuple[Any, ...]]] = []
    for run in runs:
        c4 = np.array(initial.center)
        G4 = np.array(initial.generators)
        steps = [(c4, G4)]
        ints: list[tuple[Any, ...]] = []
        for k in range(n_periods):
            if run is None:
                state_set = Zonotope._trusted(c4, G4)
                out = schedule(k, state_set)  # type: ignore[operator]
                if isinstance(out, CorrelatedInputSet):
                    u = _as_input_set(out.set, f"{where} (inputs callable, period {k})")
                    if out.shared != G4.shape[1] or u.num_generators < out.shared:
                        raise InvalidInputError(
                            f"{where}: expected the CorrelatedInputSet of period {k} to share "
                            f"{G4.shape[1]} generators (the state set's), got shared={out.shared} "
                            f"with {u.num_generators} generators"
                        )
                    shared = out.shared
                else:
                    u = _as_input_set(out, f"{where} (inputs callable, period {k})")
                    shared = 0
            else:
                u, shared = run[k], 0
            c, G = _augment(c4, G4, u, shared, prm)
            for _ in range(n_sub):
                cn, Gn, chord = step(c, G, dt, prm)
                Gn = _reduce_raw(cn, Gn, order, slack=8)
                ints.append(chord)
                c, G = cn, Gn
                steps.append((c[:4].copy(), G[:4].copy()))
            c4, G4 = c[:4].copy(), G[:4].copy()
            G4 = G4[:, np.any(G4 != 0.0, axis=0)]
        all_steps.append(steps)
        all_ints.append(ints)

    if len(runs) == 1:
        step_sets = [Zonotope._trusted(c_, G_) for c_, G_ in all_steps[0]]
        raw = all_ints[0]

        def build() -> list[Zonotope]:
            out = []
            for chord in raw:
                ci, Gi = _chord_set(chord)
                out.append(Zonotope._trusted(ci[:4], _reduce_raw(ci[:4], Gi[:4], order)))
            return out

    else:
        step_sets = []
        for j in range(len(times)):
            cj, Gj = _merge_template([s[j] for s in all_steps], order)
            step_sets.append(Zonotope._trusted(cj, Gj))

        def build() -> list[Zonotope]:
            out = []
            for j in range(len(times) - 1):
                cj, Gj = _merge_template([(lambda z: (z[0][:4], z[1][:4]))(_chord_set(s[j])) for s in all_ints], order)
                out.append(Zonotope._trusted(cj, Gj))
            return out

    return Flowpipe(
        step_sets=step_sets,
        times_s=times,
        policy_period_s=T,
        substeps=n_sub,
        integration=integration,
        params=prm,
        _interval_builder=build,
        pieces=len(runs),
        piece_sets=None if len(runs) == 1 else [[Zonotope._trusted(*s[j]) for s in all_steps] for j in range(len(times))],
    )
