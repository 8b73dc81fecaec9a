"""Taylor models: polynomials of bounded degree over the factor box ``[-1, 1]^m`` plus an interval.

A :class:`TaylorModel` ``T = (p, [lo, hi])`` stands for the set of functions ``f`` of the
factors ``xi`` with ``f(xi) - p(xi) in [lo, hi]`` for every ``xi`` in the box; arithmetic on
Taylor models is sound in that sense (Makino & Berz, "Taylor models and other validated
functional inclusion methods", 2003): a product's terms above the degree are bounded over the
box and moved into the interval, and ``sin`` / ``cos`` use their Taylor series to the degree
with the Lagrange remainder.

A vector of Taylor models over the same factors is a :class:`TaylorModelSet`: the image of the
box, a non-convex set. Unlike a zonotope it keeps products of factors (``v * theta``,
``theta ** 2``), which is what a vehicle's reachable positions depend on when its heading
spreads. Its support function is bounded from above by branch and bound over the factor box
(:meth:`TaylorModelSet.support_upper`), which gives a convex outer polygon of any 2-D
projection (:meth:`TaylorModelSet.outer_polygon`) and a zonotope enclosure
(:meth:`TaylorModelSet.to_zonotope`).

Floating point: coefficients are computed in double precision and every operation widens its
interval by a relative margin (``_MARGIN = 1e-12`` times the magnitudes involved: the operands'
intervals and coefficient sums, each monomial lying in [-1, 1]), far above the rounding error
of the few operations per coefficient.
"""

from __future__ import annotations

import heapq
import itertools
import math
from dataclasses import dataclass
from functools import lru_cache
from typing import Any

import numpy as np

from reach.errors import InvalidInputError, ShapeError

__all__ = ["PolyBasis", "TaylorModel", "TaylorModelSet", "SupportBound"]

_MARGIN = 1e-12
_ABS_MARGIN = 1e-13
#: Scale of the Lagrange remainder of the sin / cos series (1; 0 only for the soundness canary).
_SERIES_REMAINDER_SCALE = 1.0


class PolyBasis:
    """The monomials of degree ``<= degree`` in ``nvars`` factors, with product and derivative tables."""

    def __init__(self, nvars: int, degree: int) -> None:
        if not (isinstance(nvars, int) and nvars >= 1):
            raise InvalidInputError(f"PolyBasis: expected nvars an int >= 1, got {nvars!r}")
        if not (isinstance(degree, int) and 1 <= degree <= 6):
            raise InvalidInputError(f"PolyBasis: expected degree an int in [1, 6], got {degree!r}")
        size = math.comb(nvars + degree, degree)
        if size > 50_000:
            raise InvalidInputError(f"PolyBasis: {nvars} factors at degree {degree} give {size} monomials "
                                    f"(expected at most 50000); use fewer factors or a lower degree")
        self.nvars, self.degree = nvars, degree
        exps: list[tuple[int, ...]] = []
        for d in range(degree + 1):
            for combo in itertools.combinations_with_replacement(range(nvars), d):
                e = [0] * nvars
                for v in combo:
                    e[v] += 1
                exps.append(tuple(e))
        self.size = len(exps)
        self.exps = np.array(exps, dtype=np.int64).reshape(self.size, nvars)
        self.deg = self.exps.sum(axis=1)
        index = {e: i for i, e in enumerate(exps)}
        self._index = index
        # products whose degree stays within the basis
        I, J, K = [], [], []
        first_of_degree = [int(np.searchsorted(self.deg, d)) for d in range(degree + 2)]
        for i, ei in enumerate(exps):
            di = int(self.deg[i])
            for j in range(first_of_degree[degree - di + 1]):
                ej = exps[j]
                I.append(i)
                J.append(j)
                K.append(index[tuple(a + b for a, b in zip(ei, ej, strict=True))])
        self.prod_i = np.array(I, dtype=np.int64)
        self.prod_j = np.array(J, dtype=np.int64)
        self.prod_k = np.array(K, dtype=np.int64)
        # even monomials (every exponent even): their range over the box is [0, 1], else [-1, 1]
        self.even = np.all(self.exps % 2 == 0, axis=1)
        # derivative tables: d/dxi_v maps monomial src to factor * monomial dst
        self.deriv: list[tuple[np.ndarray, np.ndarray, np.ndarray]] = []
        for v in range(nvars):
            src = np.nonzero(self.exps[:, v] >= 1)[0]
            dst = np.array(
                [index[tuple(int(x) - (k == v) for k, x in enumerate(exps[s]))] for s in src], dtype=np.int64
            )
            self.deriv.append((src, dst, self.exps[src, v].astype(float)))
        # each monomial as up to `degree` (factor, exponent) pairs, padded with factor -1
        fv = np.full((self.size, degree), -1, dtype=np.int64)
        fe = np.zeros((self.size, degree), dtype=np.int64)
        for i in range(self.size):
            nz = np.nonzero(self.exps[i])[0]
            fv[i, :len(nz)] = nz
            fe[i, :len(nz)] = self.exps[i, nz]
        self.factor_var, self.factor_exp = fv, fe
        self._fv = np.where(fv < 0, nvars, fv)  # padding -> the table's row of ones

    def index_of(self, exponents: tuple[int, ...]) -> int:
        """The position of the monomial with these exponents (one per factor)."""
        e = tuple(int(x) for x in exponents)
        if e not in self._index:
            raise InvalidInputError(
                f"PolyBasis.index_of: expected {self.nvars} exponents of total degree <= {self.degree}, got "
                f"{exponents!r}"
            )
        return self._index[e]

    def derivative_matrix(self, coeffs: np.ndarray) -> np.ndarray:
        """Shape ``(nvars, size)``: row ``v`` is the coefficient vector of ``d p / d xi_v``."""
        out = np.zeros((self.nvars, self.size))
        for v, (src, dst, f) in enumerate(self.deriv):
            np.add.at(out[v], dst, f * coeffs[src])
        return out

    def monomials_at(self, points: np.ndarray) -> np.ndarray:
        """Values of every monomial at ``points`` (shape ``(k, nvars)``) -> shape ``(k, size)``."""
        P = np.atleast_2d(np.asarray(points, dtype=float))
        k = P.shape[0]
        # table[k, v, e] = P[k, v] ** e, with a last row v = nvars of ones (padding)
        table = np.ones((k, self.nvars + 1, self.degree + 1))
        for e in range(1, self.degree + 1):
            table[:, :-1, e] = table[:, :-1, e - 1] * P
        out = table[:, self._fv[:, 0], self.factor_exp[:, 0]]
        for c in range(1, self.degree):
            out = out * table[:, self._fv[:, c], self.factor_exp[:, c]]
        return out

    def monomial_ranges(self, lower: np.ndarray, upper: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Interval enclosures of every monomial over the box ``[lower, upper]`` (exact per factor)."""
        lower = np.asarray(lower, dtype=float)
        upper = np.asarray(upper, dtype=float)
        tlo = np.ones((self.nvars + 1, self.degree + 1))
        thi = np.ones((self.nvars + 1, self.degree + 1))
        for e in range(1, self.degree + 1):
            a, b = lower ** e, upper ** e
            plo, phi = np.minimum(a, b), np.maximum(a, b)
            if e % 2 == 0:
                plo = np.where((lower < 0) & (upper > 0), 0.0, plo)
            tlo[:-1, e], thi[:-1, e] = plo, phi
        lo = tlo[self._fv[:, 0], self.factor_exp[:, 0]]
        hi = thi[self._fv[:, 0], self.factor_exp[:, 0]]
        for c in range(1, self.degree):
            flo = tlo[self._fv[:, c], self.factor_exp[:, c]]
            fhi = thi[self._fv[:, c], self.factor_exp[:, c]]
            c1, c2, c3, c4 = lo * flo, lo * fhi, hi * flo, hi * fhi
            lo = np.minimum(np.minimum(c1, c2), np.minimum(c3, c4))
            hi = np.maximum(np.maximum(c1, c2), np.maximum(c3, c4))
        return lo, hi


@lru_cache(maxsize=8)
def basis(nvars: int, degree: int) -> PolyBasis:
    """A cached :class:`PolyBasis` (building the tables costs tens of milliseconds)."""
    return PolyBasis(nvars, degree)


def _coeff_mass(t: TaylorModel) -> float:
    """``sum |coeffs|``: every monomial lies in [-1, 1], so a rounding error of relative size
    ``e`` in each coefficient moves the polynomial by at most ``e`` times this."""
    return float(np.abs(t.coeffs).sum())


def _widen(lo: float, hi: float, scale: float) -> tuple[float, float]:
    m = _MARGIN * scale + _ABS_MARGIN
    return lo - m, hi + m


@dataclass(frozen=True)
class TaylorModel:
    """``p(xi) + [lo, hi]`` over ``xi in [-1, 1]^m``; ``coeffs`` in the order of ``basis.exps``."""

    basis: PolyBasis
    coeffs: np.ndarray
    lo: float = 0.0
    hi: float = 0.0

    # ---- constructors -------------------------------------------------------------------
    @staticmethod
    def constant(b: PolyBasis, value: float) -> TaylorModel:
        c = np.zeros(b.size)
        c[0] = value
        return TaylorModel(b, c)

    @staticmethod
    def affine(b: PolyBasis, value: float, gradient: dict[int, float] | np.ndarray) -> TaylorModel:
        """``value + sum_v gradient[v] * xi_v``."""
        c = np.zeros(b.size)
        c[0] = value
        items = gradient.items() if isinstance(gradient, dict) else enumerate(np.asarray(gradient, dtype=float))
        for v, g in items:
            c[1 + int(v)] = float(g)  # the degree-1 monomials follow the constant, in factor order
        return TaylorModel(b, c)

    # ---- ranges -------------------------------------------------------------------------
    def poly_bound(self) -> tuple[float, float]:
        """An enclosure of the polynomial part over the box (no remainder)."""
        c = self.coeffs[1:]
        ev = self.basis.even[1:]
        lo = self.coeffs[0] + np.sum(np.where(ev, np.minimum(c, 0.0), -np.abs(c)))
        hi = self.coeffs[0] + np.sum(np.where(ev, np.maximum(c, 0.0), np.abs(c)))
        return _widen(float(lo), float(hi), float(np.abs(self.coeffs).sum()))

    def bound(self) -> tuple[float, float]:
        """An enclosure of every function the model stands for, over the box."""
        lo, hi = self.poly_bound()
        return lo + self.lo, hi + self.hi

    # ---- arithmetic ---------------------------------------------------------------------
    def __add__(self, other: TaylorModel | float) -> TaylorModel:
        if isinstance(other, TaylorModel):
            scale = abs(self.lo) + abs(self.hi) + abs(other.lo) + abs(other.hi) + _coeff_mass(self) + _coeff_mass(other)
            return TaylorModel(
                self.basis, self.coeffs + other.coeffs, *_widen(self.lo + other.lo, self.hi + other.hi, scale)
            )
        c = self.coeffs.copy()
        c[0] += float(other)
        return TaylorModel(self.basis, c, *_widen(self.lo, self.hi, abs(float(other)) + abs(float(self.coeffs[0]))))

    __radd__ = __add__

    def __neg__(self) -> TaylorModel:
        return TaylorModel(self.basis, -self.coeffs, -self.hi, -self.lo)

    def __sub__(self, other: TaylorModel | float) -> TaylorModel:
        return self + (-other)

    def scale(self, k: float) -> TaylorModel:
        k = float(k)
        lo, hi = (k * self.lo, k * self.hi) if k >= 0 else (k * self.hi, k * self.lo)
        return TaylorModel(self.basis, k * self.coeffs, *_widen(lo, hi, abs(lo) + abs(hi) + abs(k) * _coeff_mass(self)))

    def __mul__(self, other: TaylorModel | float) -> TaylorModel:
        if not isinstance(other, TaylorModel):
            return self.scale(float(other))
        b = self.basis
        a_c, o_c = self.coeffs, other.coeffs
        terms = a_c[b.prod_i] * o_c[b.prod_j]
        out = np.zeros(b.size)
        np.add.at(out, b.prod_k, terms)
        kept_abs = float(np.abs(terms).sum())
        total_abs = float(np.abs(a_c).sum() * np.abs(o_c).sum())
        trunc = max(0.0, total_abs - kept_abs) + _MARGIN * total_abs
        pa, pb = self.poly_bound(), other.poly_bound()
        lo, hi = -trunc, trunc
        for (x0, x1), (y0, y1) in (
            (pa, (other.lo, other.hi)),
            (pb, (self.lo, self.hi)),
            ((self.lo, self.hi), (other.lo, other.hi)),
        ):
            prods = (x0 * y0, x0 * y1, x1 * y0, x1 * y1)
            lo += min(prods)
            hi += max(prods)
        return TaylorModel(b, out, *_widen(lo, hi, total_abs + abs(lo) + abs(hi)))

    __rmul__ = __mul__

    def _series(self, derivs: list[list[float]]) -> list[TaylorModel]:
        """For each list ``f`` of derivatives at ``c0 = p(0)``: ``sum_n f[n] h^n / n!`` plus the
        Lagrange remainder ``[-1, 1] r^(d+1) / (d+1)!`` (valid for sin and cos, whose derivatives
        are bounded by 1), with ``h = self - c0`` and ``r`` a bound of ``|h|``. The powers of
        ``h`` are computed once for all the lists."""
        d = self.basis.degree
        c0 = float(self.coeffs[0])
        h = self - c0
        hlo, hhi = h.bound()
        r = max(abs(hlo), abs(hhi))
        powers = [h]
        for _ in range(2, d + 1):
            powers.append(powers[-1] * h)
        rem = _SERIES_REMAINDER_SCALE * r ** (d + 1) / math.factorial(d + 1)
        out = []
        for f in derivs:
            t = TaylorModel.constant(self.basis, f[0])
            for n in range(1, d + 1):
                t = t + powers[n - 1].scale(f[n] / math.factorial(n))
            out.append(TaylorModel(self.basis, t.coeffs, *_widen(t.lo - rem, t.hi + rem, rem + abs(t.lo) + abs(t.hi))))
        return out

    def _derivs_sin_cos(self) -> tuple[list[float], list[float]]:
        c0 = float(self.coeffs[0])
        d = self.basis.degree
        sin_seq = [math.sin(c0), math.cos(c0), -math.sin(c0), -math.cos(c0)]
        cos_seq = [math.cos(c0), -math.sin(c0), -math.cos(c0), math.sin(c0)]
        return [sin_seq[n % 4] for n in range(d + 1)], [cos_seq[n % 4] for n in range(d + 1)]

    def cos(self) -> TaylorModel:
        return self._series([self._derivs_sin_cos()[1]])[0]

    def sin(self) -> TaylorModel:
        return self._series([self._derivs_sin_cos()[0]])[0]

    def sin_cos(self) -> tuple[TaylorModel, TaylorModel]:
        """``(sin, cos)`` sharing the powers of ``h`` (the same models as :meth:`sin`, :meth:`cos`)."""
        s, c = self._series(list(self._derivs_sin_cos()))
        return s, c


@dataclass(frozen=True)
class SupportBound:
    """An upper bound on ``max d . s`` over a :class:`TaylorModelSet`; ``lower`` is the value
    ``d . p(point) + `` (the remainder's upper end) at the factor ``point`` found, so the
    polynomial part of the maximum lies in ``[lower, upper]``; ``boxes`` sub-boxes were bounded."""

    upper: float
    lower: float
    boxes: int
    point: np.ndarray


class TaylorModelSet:
    """A vector of Taylor models over the same factor box: the (non-convex) image of ``[-1, 1]^m``."""

    def __init__(self, models: list[TaylorModel]) -> None:
        if not models:
            raise ShapeError("TaylorModelSet: expected at least one Taylor model, got none")
        b = models[0].basis
        if any(m.basis is not b for m in models):
            raise InvalidInputError("TaylorModelSet: expected Taylor models over one basis")
        self.models = list(models)
        self.basis = b
        self.dim = len(models)
        self._coeffs = np.stack([m.coeffs for m in models])
        self._rem = np.array([[m.lo, m.hi] for m in models])
        self._dmats: np.ndarray | None = None
        self._d2: np.ndarray | None = None

    def _derivs(self) -> np.ndarray:
        if self._dmats is None:
            self._dmats = np.stack([self.basis.derivative_matrix(c) for c in self._coeffs])
        return self._dmats

    def interval_hull(self) -> tuple[np.ndarray, np.ndarray]:
        b = [m.bound() for m in self.models]
        return np.array([x[0] for x in b]), np.array([x[1] for x in b])

    def encloses(self, factors: Any, states: Any, *, tol: float = 1e-9) -> np.ndarray:
        """Whether each state lies in the model's value at its factor point: ``states[i] -
        p(factors[i])`` inside the remainder interval (widened by ``tol``). This is the
        functional inclusion a Taylor model guarantees, stronger than membership in the set."""
        F = np.atleast_2d(np.asarray(factors, dtype=float))
        X = np.atleast_2d(np.asarray(states, dtype=float))
        if F.shape[1] != self.basis.nvars or X.shape != (F.shape[0], self.dim):
            raise ShapeError(
                f"TaylorModelSet.encloses: expected factors (k, {self.basis.nvars}) and states (k, {self.dim}), "
                f"got {F.shape} and {X.shape}"
            )
        err = X - self.evaluate(F)
        return np.all((err >= self._rem[:, 0] - tol) & (err <= self._rem[:, 1] + tol), axis=1)

    def evaluate(self, factors: np.ndarray) -> np.ndarray:
        """The polynomial parts at factor points (shape ``(k, m)``) -> shape ``(k, dim)``."""
        return self.basis.monomials_at(np.asarray(factors, dtype=float)) @ self._coeffs.T

    def to_zonotope(self) -> Any:
        """A zonotope enclosure: the linear part keeps its factors; every higher monomial and
        the remainder go into one interval per dimension."""
        from reach.sets.zonotope import Zonotope

        b = self.basis
        lin = self._coeffs[:, 1:1 + b.nvars]
        high = self._coeffs[:, 1 + b.nvars:]
        ev = b.even[1 + b.nvars:]
        mid = np.where(ev, high / 2.0, 0.0).sum(axis=1)
        rad = np.where(ev, np.abs(high) / 2.0, np.abs(high)).sum(axis=1)
        rlo, rhi = self._rem[:, 0], self._rem[:, 1]
        center = self._coeffs[:, 0] + mid + (rlo + rhi) / 2.0
        radius = rad + (rhi - rlo) / 2.0
        radius = radius + _MARGIN * (np.abs(self._coeffs).sum(axis=1) + np.abs(self._rem).sum(axis=1)) + _ABS_MARGIN
        return Zonotope(center, np.hstack([lin, np.diag(radius)]))

    def _hessians(self) -> np.ndarray:
        """Shape ``(dim, m * m, size)``: the coefficient vectors of every second derivative."""
        if self._d2 is None:
            b = self.basis
            D1 = self._derivs()
            self._d2 = np.stack(
                [np.concatenate([b.derivative_matrix(D1[k, i]) for i in range(b.nvars)]) for k in range(self.dim)]
            )
        return self._d2

    def support_upper(self, direction: Any, *, tol: float = 1e-3, max_boxes: int = 400) -> SupportBound:
        """A sound upper bound on ``max_{s in set} direction . s`` by branch and bound over the box.

        On a sub-box with centre ``c`` and half-widths ``w``, the polynomial ``f = direction . p``
        is first maximised exactly along the factors where it is monotone (its derivative's
        interval over the sub-box has one sign: the factor is fixed at that end). Over the
        remaining factors ``f(c + delta) = f(c) + g . delta + delta^T H(zeta) delta / 2`` with
        ``g``, ``H(c)`` the gradient and Hessian at ``c`` and ``H(zeta) - H(c)`` bounded by the
        Hessian's interval over the sub-box; the quadratic's maximum over the sub-box is bounded
        by the smaller of a term-wise bound and, with ``lam >= max(0, lambda_max(H(c)))``,
        ``g^T (lam I - H(c))^{-1} g / 2 + lam |w|^2 / 2`` (the unconstrained maximum of a concave
        quadratic that dominates it). The sub-box with the largest bound is split along the
        factor with the widest derivative interval, until the gap to the best point value
        found is below ``tol`` times the set's width along ``direction`` or ``max_boxes``
        sub-boxes were bounded. The remainder interval is added.

        Floating point: the polynomial's values, derivatives and interval enclosures are
        computed in double precision with a relative margin (1e-9 of the coefficient
        magnitudes); the concave-quadratic bound uses a floating-point eigenvalue (shifted by
        1e-6 of the Hessian's magnitude) and linear solve (value widened by 1e-9). This is not
        interval-verified linear algebra; the margins are far above the rounding errors of
        these small (at most factors x factors) problems.
        """
        d = np.asarray(direction, dtype=float).reshape(-1)
        if d.shape != (self.dim,) or not np.all(np.isfinite(d)):
            raise ShapeError(
                f"TaylorModelSet.support_upper: expected a finite direction of shape ({self.dim},), got "
                f"{np.shape(direction)}"
            )
        b = self.basis
        m = b.nvars
        coeffs = d @ self._coeffs
        from scipy import sparse

        Dd = np.tensordot(d, self._derivs(), axes=1)  # (m, size)
        D, Dp, Dn = (sparse.csr_matrix(X) for X in (Dd, np.maximum(Dd, 0.0), np.minimum(Dd, 0.0)))
        if b.degree >= 2:
            D2d = np.tensordot(d, self._hessians(), axes=1)  # (m*m, size)
            D2, D2p, D2n = (sparse.csr_matrix(X) for X in (D2d, np.maximum(D2d, 0.0), np.minimum(D2d, 0.0)))
        rem_hi = float(np.sum(np.where(d >= 0, d * self._rem[:, 1], d * self._rem[:, 0])))
        scale = float(np.abs(coeffs).sum()) + 1.0
        margin = 1e-9 * scale + _ABS_MARGIN

        def value(points: np.ndarray) -> np.ndarray:
            return b.monomials_at(points) @ coeffs

        def bound_box(
            lo: np.ndarray, hi: np.ndarray
        ) -> tuple[float, np.ndarray, np.ndarray, np.ndarray, tuple[float, np.ndarray]]:
            lo, hi = lo.copy(), hi.copy()
            mlo, mhi = b.monomial_ranges(lo, hi)
            glo = Dp @ mlo + Dn @ mhi
            ghi = Dp @ mhi + Dn @ mlo
            for _ in range(4):
                free = hi > lo
                up = free & (glo >= 0.0)
                down = free & (ghi <= 0.0)
                if not (up.any() or down.any()):
                    break
                lo[up] = hi[up]
                hi[down] = lo[down]
                mlo, mhi = b.monomial_ranges(lo, hi)
                glo = Dp @ mlo + Dn @ mhi
                ghi = Dp @ mhi + Dn @ mlo
            c = (lo + hi) / 2.0
            w = (hi - lo) / 2.0
            mc = b.monomials_at(c[None])[0]
            pc = float(mc @ coeffs)
            g = D @ mc
            cands = [np.where(g >= 0, hi, lo)]
            ub_mv = pc + float(np.sum(w * np.maximum(np.abs(glo), np.abs(ghi))))
            ub = ub_mv
            if b.degree >= 2 and np.any(w > 0):
                f = w > 0
                fi = np.nonzero(f)[0]
                rows = (fi[:, None] * m + fi[None, :]).reshape(-1)
                k = len(fi)
                Hf = (D2[rows] @ mc).reshape(k, k)
                Hlo = (D2p[rows] @ mlo + D2n[rows] @ mhi).reshape(k, k)
                Hhi = (D2p[rows] @ mhi + D2n[rows] @ mlo).reshape(k, k)
                dH = np.maximum(np.abs(Hlo - Hf), np.abs(Hhi - Hf))
                gf, wf = g[f], w[f]
                Hf = (Hf + Hf.T) / 2.0
                extra = 0.5 * float(wf @ dH @ wf)
                termwise = float(np.abs(gf) @ wf) + 0.5 * float(np.sum(np.maximum(np.diag(Hf), 0.0) * wf ** 2)) \
                    + 0.5 * float(wf @ (np.abs(Hf) - np.diag(np.abs(np.diag(Hf)))) @ wf)
                lam_max = float(np.linalg.eigvalsh(Hf)[-1])
                hn = float(np.abs(Hf).sum()) + 1.0
                lam = max(lam_max, 0.0) + 1e-6 * hn
                M_ = lam * np.eye(len(gf)) - Hf
                try:
                    z = np.linalg.solve(M_, gf)
                    concave = 0.5 * float(gf @ z) * (1 + 1e-9) + 0.5 * lam * float(wf @ wf)
                    if np.isfinite(concave) and concave >= 0:
                        termwise = min(termwise, concave)
                        step = np.zeros(m)
                        step[f] = (
                            np.clip(z, -wf, wf)
                            if lam_max < 0
                            else np.clip(np.linalg.lstsq(-Hf, gf, rcond=None)[0], -wf, wf)
                        )
                        cands.append(c + step)
                except np.linalg.LinAlgError:
                    pass
                ub = min(ub_mv, pc + termwise + extra)
            cands.append(c)
            P = np.array(cands)
            vals = value(P)
            i = int(np.argmax(vals))
            spread = w * (ghi - glo)
            return ub + margin, lo, hi, spread, (float(vals[i]), P[i])

        lo0, hi0 = -np.ones(m), np.ones(m)
        ub, lo, hi, spread, (best, best_pt) = bound_box(lo0, hi0)
        width_ref = max(1e-9, ub + self._coarse_upper(-d))
        heap = [(-ub, 0, lo, hi, spread)]
        count, boxes = 1, 1
        while heap:
            neg_ub, _, lo, hi, spread = heap[0]
            top = -neg_ub
            if top - best <= tol * width_ref or boxes >= max_boxes:
                break
            heapq.heappop(heap)
            v = int(np.argmax(spread))
            if spread[v] <= 0.0:
                heapq.heappush(heap, (neg_ub, count, lo, hi, spread))
                break
            mid = (lo[v] + hi[v]) / 2.0
            for a, bb in ((lo[v], mid), (mid, hi[v])):
                l2, h2 = lo.copy(), hi.copy()
                l2[v], h2[v] = a, bb
                u2, l2, h2, s2, (lb2, pt2) = bound_box(l2, h2)
                boxes += 1
                if lb2 > best:
                    best, best_pt = lb2, pt2
                if u2 > best:
                    count += 1
                    heapq.heappush(heap, (-u2, count, l2, h2, s2))
        upper = max(best, -heap[0][0]) if heap else best
        return SupportBound(upper=upper + rem_hi, lower=best + rem_hi, boxes=boxes, point=best_pt)

    def _coarse_upper(self, direction: np.ndarray) -> float:
        """A coarse upper bound on ``max direction . p`` (polynomial part, from coefficient magnitudes)."""
        return TaylorModel(self.basis, np.asarray(direction, dtype=float) @ self._coeffs).poly_bound()[1]

    def outer_polygon(self, dims: tuple[int, int] = (0, 1), *, directions: int = 64, tol: float = 1e-3,
                      max_boxes: int = 400) -> Any:
        """A convex polygon (shapely) containing the set's projection on ``dims``: the
        intersection of the half-planes of ``directions`` sound support bounds."""
        from shapely.geometry import Polygon

        i, j = dims
        if not (0 <= i < self.dim and 0 <= j < self.dim and i != j):
            raise InvalidInputError(
                f"TaylorModelSet.outer_polygon: expected two distinct dims in [0, {self.dim}), got {dims!r}"
            )
        if directions < 3:
            raise InvalidInputError(f"TaylorModelSet.outer_polygon: expected directions >= 3, got {directions!r}")
        angles = 2 * math.pi * np.arange(directions) / directions
        normals = np.stack([np.cos(angles), np.sin(angles)], axis=1)
        from scipy.spatial import HalfspaceIntersection

        h = np.empty(directions)
        for k, n in enumerate(normals):
            d = np.zeros(self.dim)
            d[i], d[j] = n
            h[k] = self.support_upper(d, tol=tol, max_boxes=max_boxes).upper
        # an interior point: the image of the box centre lies inside every half-plane
        centre = self._coeffs[[i, j], 0] + (self._rem[[i, j], 0] + self._rem[[i, j], 1]) / 2.0
        slack = h - normals @ centre
        if np.any(slack <= 0):
            raise InvalidInputError("TaylorModelSet.outer_polygon: a support bound lies below the set's centre")
        hs = HalfspaceIntersection(np.hstack([normals, -h[:, None]]), centre)
        return Polygon(hs.intersections).convex_hull
