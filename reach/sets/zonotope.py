"""Zonotopes and intervals (boxes): the set representations of ``reach``.

A zonotope is ``Z = {c + G a : a in [-1, 1]^p}`` with center ``c`` (shape ``(n,)``) and
generator matrix ``G`` (shape ``(n, p)``). An interval (axis-aligned box) *is* a zonotope
whose generators are its diagonal radii, so :class:`Interval` subclasses :class:`Zonotope`
and every operation written once for zonotopes applies to boxes (the LazySets pattern).

Every method says whether its result is exact or an over-approximation. All arrays are
validated (shape, finiteness) at construction and stored read-only; operations return new
objects.

References:
    [1] A. Girard, "Reachability of uncertain linear systems using zonotopes", HSCC 2005.
    [2] M. Althoff, "Reachability analysis and its application to the safety assessment of
        autonomous cars", PhD thesis, TU Munich, 2010 (support function, Eq. 2.4;
        containment by linear programming).
"""

from __future__ import annotations

import itertools
from collections.abc import Sequence
from typing import Any

import numpy as np
from scipy.optimize import linprog

from reach._validate import FloatArray, as_matrix, as_vector, check_option
from reach.errors import InvalidInputError, ShapeError, SolverError

__all__ = ["Zonotope", "Interval"]

_REDUCE_METHODS = ("girard", "pca")


class Zonotope:
    """A zonotope ``{c + G a : ||a||_inf <= 1}``.

    Args:
        center: shape ``(n,)``, finite.
        generators: shape ``(n, p)``, finite; ``p`` may be 0 (a point).

    Raises:
        ShapeError: if the shapes disagree or are not 1-D / 2-D.
        NonFiniteError: if any entry is NaN or infinite.
    """

    __slots__ = ("_c", "_G")

    def __init__(self, center: Any, generators: Any) -> None:
        c = as_vector(center, where="Zonotope", name="center")
        G = as_matrix(generators, where="Zonotope", name="generators", rows=c.shape[0])
        self._c = c
        self._G = G

    @classmethod
    def _trusted(cls, c: np.ndarray, G: np.ndarray) -> Zonotope:
        """Build without validation, for internal use on arrays already known finite."""
        z = object.__new__(Zonotope)
        c = np.array(c, dtype=np.float64)
        G = np.array(G, dtype=np.float64)
        c.setflags(write=False)
        G.setflags(write=False)
        z._c = c
        z._G = G
        return z

    @classmethod
    def _adopt(cls, c: np.ndarray, G: np.ndarray) -> Zonotope:
        """Build around float64 arrays that nothing else holds (made read-only, not copied),
        for internal use on arrays already known finite."""
        z = object.__new__(Zonotope)
        c.setflags(write=False)
        G.setflags(write=False)
        z._c = c
        z._G = G
        return z

    # ------------------------------------------------------------------ protocol
    @property
    def center(self) -> FloatArray:
        """The center ``c``, shape ``(n,)`` (read-only)."""
        return self._c

    @property
    def generators(self) -> FloatArray:
        """The generator matrix ``G``, shape ``(n, p)`` (read-only)."""
        return self._G

    @property
    def dim(self) -> int:
        """The ambient dimension ``n``."""
        return int(self._c.shape[0])

    @property
    def num_generators(self) -> int:
        """The number of generators ``p``."""
        return int(self._G.shape[1])

    @property
    def order(self) -> float:
        """The order ``p / n``."""
        return self.num_generators / max(self.dim, 1)

    def __repr__(self) -> str:
        return f"{type(self).__name__}(dim={self.dim}, generators={self.num_generators})"

    # ------------------------------------------------------------------ operations
    def linear_map(self, matrix: Any) -> Zonotope:
        """The image ``{M z : z in Z}`` = ``(M c, M G)``. Exact.

        Args:
            matrix: shape ``(m, n)``.
        """
        M = as_matrix(matrix, where="Zonotope.linear_map", name="matrix")
        if M.shape[1] != self.dim:
            raise ShapeError(
                f"Zonotope.linear_map: expected a matrix with {self.dim} columns, got shape {M.shape}"
            )
        return Zonotope._trusted(M @ self._c, M @ self._G)

    def translate(self, vector: Any) -> Zonotope:
        """The set ``Z + v``. Exact; an Interval stays an Interval."""
        v = as_vector(vector, where=f"{type(self).__name__}.translate", name="vector", dim=self.dim)
        return Zonotope._trusted(self._c + v, self._G)

    def minkowski_sum(self, other: Zonotope) -> Zonotope:
        """The Minkowski sum ``Z1 + Z2`` = ``(c1 + c2, [G1 G2])``. Exact."""
        other = _check_set(other, "Zonotope.minkowski_sum", "other")
        if other.dim != self.dim:
            raise ShapeError(
                f"Zonotope.minkowski_sum: expected a set of dimension {self.dim}, got {other.dim}"
            )
        return Zonotope._trusted(self._c + other._c, np.hstack([self._G, other._G]))

    def cartesian_product(self, other: Zonotope) -> Zonotope:
        """The product ``Z1 x Z2`` (block-diagonal generators). Exact."""
        other = _check_set(other, "Zonotope.cartesian_product", "other")
        n1, p1 = self._G.shape
        n2, p2 = other._G.shape
        G = np.zeros((n1 + n2, p1 + p2))
        G[:n1, :p1] = self._G
        G[n1:, p1:] = other._G
        return Zonotope._trusted(np.concatenate([self._c, other._c]), G)

    def project(self, dims: Sequence[int]) -> Zonotope:
        """The projection onto the coordinates ``dims`` (in that order). Exact."""
        idx = _check_dims(dims, self.dim, f"{type(self).__name__}.project")
        return Zonotope._trusted(self._c[idx], self._G[idx, :])

    def radius_vector(self) -> FloatArray:
        """Per-axis radius of the interval hull, ``sum_j |G_ij|``."""
        return np.abs(self._G).sum(axis=1)

    def interval_hull(self) -> Interval:
        """The smallest box containing Z: ``c +- sum_j |G_:j|``. Exact hull (the box is an
        over-approximation of Z unless Z is a box)."""
        r = self.radius_vector()
        return Interval._trusted_bounds(self._c - r, self._c + r)

    def support(self, direction: Any) -> float:
        """The support function ``rho(d) = max_{z in Z} d.z = c.d + ||G^T d||_1``
        (Eq. 2.4 of [2]). Exact."""
        d = as_vector(direction, where="Zonotope.support", name="direction", dim=self.dim)
        return float(self._c @ d + np.abs(self._G.T @ d).sum())

    def support_many(self, directions: Any) -> FloatArray:
        """Support function for each row of ``directions`` (shape ``(k, n)``). Exact."""
        D = as_matrix(directions, where="Zonotope.support_many", name="directions")
        if D.shape[1] != self.dim:
            raise ShapeError(
                f"Zonotope.support_many: expected directions with {self.dim} columns, got {D.shape}"
            )
        return D @ self._c + np.abs(D @ self._G).sum(axis=1)

    def vertices_of_box_factors(self) -> FloatArray:
        """All points ``c + G a`` for ``a`` in ``{-1, 1}^p`` (only for small ``p``)."""
        p = self.num_generators
        if p > 16:
            raise InvalidInputError(
                f"Zonotope.vertices_of_box_factors: expected at most 16 generators, got {p}"
            )
        signs = np.array(list(itertools.product((-1.0, 1.0), repeat=p))).reshape(-1, p)
        return self._c + signs @ self._G.T

    # ------------------------------------------------------------------ membership
    def contains_point(self, point: Any, *, tol: float = 1e-9) -> bool:
        """Whether ``point`` lies in Z, decided by the LP ``exists a in [-1, 1]^p: G a = p - c``.

        Exact up to the LP's feasibility tolerance ``tol`` (absolute, scaled by the set's size).
        """
        x = as_vector(point, where="Zonotope.contains_point", name="point", dim=self.dim)
        return bool(self._contains_lp(x, tol))

    def _contains_lp(self, x: np.ndarray, tol: float) -> bool:
        d = x - self._c
        G = self._G
        n, p = G.shape
        scale = 1.0 + float(np.abs(G).sum(axis=1).max(initial=0.0)) + float(np.abs(d).max(initial=0.0))
        if p == 0:
            return bool(np.all(np.abs(d) <= tol * scale))
        # minimise t subject to -t <= G a - d <= t, -1 <= a <= 1; member iff t* <= tol.
        c = np.zeros(p + 1)
        c[-1] = 1.0
        A = np.block([[G, -np.ones((n, 1))], [-G, -np.ones((n, 1))]])
        b = np.concatenate([d, -d])
        bounds = [(-1.0, 1.0)] * p + [(0.0, None)]
        res = linprog(c, A_ub=A, b_ub=b, bounds=bounds, method="highs")
        if res.status != 0:
            raise SolverError(f"Zonotope.contains_point: LP failed ({res.message})")
        return bool(res.fun <= tol * scale)

    def contains_points(self, points: Any, *, tol: float = 1e-9) -> np.ndarray:
        """Membership of each row of ``points`` (shape ``(m, n)``); a boolean array. Exact.

        Algorithm: for a full-dimensional Z with few enough generators, the H-representation
        (every facet normal is orthogonal to ``n - 1`` generators) is enumerated once and the
        points are tested against it in one matrix product; otherwise each point is decided
        by the LP of :meth:`contains_point`.
        """
        P = as_matrix(points, where="Zonotope.contains_points", name="points")
        if P.shape[1] != self.dim:
            raise ShapeError(
                f"Zonotope.contains_points: expected points with {self.dim} columns, got {P.shape}"
            )
        G = self._G
        n, p = G.shape
        D = P - self._c
        r = np.abs(G).sum(axis=1)
        scale = 1.0 + float(r.max(initial=0.0))
        inside_hull = np.all(np.abs(D) <= r + tol * scale, axis=1)
        out = np.zeros(P.shape[0], dtype=bool)
        if not inside_hull.any():
            return out
        H = self.halfspaces()
        if H is None:
            for i in np.nonzero(inside_hull)[0]:
                out[i] = self._contains_lp(P[i], tol)
            return out
        normals, offsets = H
        lhs = np.abs(D[inside_hull] @ normals.T)  # (m', k)
        out[inside_hull] = np.all(lhs <= offsets + tol * scale, axis=1)
        return out

    def halfspaces(self, max_facets: int = 400_000) -> tuple[FloatArray, FloatArray] | None:
        """Facet normals ``N`` (unit rows) and offsets ``h`` with ``Z = {z : |N (z - c)| <= h}``.

        Exact for a full-dimensional zonotope. Returns ``None`` when Z is not full-dimensional,
        or when the enumeration would exceed ``max_facets`` candidate normals.
        """
        G = self._G
        n, p = G.shape
        if n == 1:
            return np.ones((1, 1)), np.array([float(np.abs(G).sum())])
        keep = np.linalg.norm(G, axis=0) > 1e-14 * (1.0 + np.abs(G).max(initial=0.0))
        Gk = G[:, keep]
        pk = Gk.shape[1]
        if pk < n or np.linalg.matrix_rank(Gk) < n:
            return None
        from math import comb

        if comb(pk, n - 1) > max_facets:
            return None
        combos = np.array(list(itertools.combinations(range(pk), n - 1)), dtype=np.intp)
        # generalised cross product: normal_i = (-1)^i det(minor without row i)
        sub = Gk[:, combos]  # (n, k, n-1)
        sub = np.moveaxis(sub, 1, 0)  # (k, n, n-1)
        normals = np.empty((combos.shape[0], n))
        rows = np.arange(n)
        for i in range(n):
            minor = sub[:, rows != i, :]
            normals[:, i] = ((-1) ** i) * np.linalg.det(minor)
        norms = np.linalg.norm(normals, axis=1)
        good = norms > 1e-12 * (1.0 + norms.max(initial=0.0))
        normals = normals[good] / norms[good, None]
        offsets = np.abs(normals @ Gk).sum(axis=1)
        return normals, offsets

    # ------------------------------------------------------------------ reduction
    def reduce(self, order: float, method: str = "girard") -> Zonotope:
        """A zonotope with at most ``ceil(order * n)`` generators that contains Z.

        Over-approximation. ``"girard"`` ([1]): keep the ``floor(order*n) - n`` generators
        with the largest ``||g||_1 - ||g||_inf``, replace the rest by their interval hull
        (n axis-aligned generators). ``"pca"``: the same split, but the discarded
        generators are boxed in the frame of their principal axes.

        Raises:
            InvalidInputError: if ``order < 1``.
            UnknownOptionError: for another method name.
        """
        check_option(method, _REDUCE_METHODS, where="Zonotope.reduce", name="method")
        if not np.isfinite(order) or order < 1:
            raise InvalidInputError(f"Zonotope.reduce: expected order >= 1, got {order!r}")
        n, p = self._G.shape
        target = int(np.floor(order * n))
        if p <= target:
            return self
        G = self._G
        keep_count = max(target - n, 0)
        score = np.abs(G).sum(axis=0) - np.abs(G).max(axis=0)
        idx = np.argsort(-score, kind="stable")
        kept = G[:, idx[:keep_count]]
        rest = G[:, idx[keep_count:]]
        if method == "girard":
            boxed = np.diag(np.abs(rest).sum(axis=1))
        else:
            u, _, _ = np.linalg.svd(rest, full_matrices=True)
            boxed = u @ np.diag(np.abs(u.T @ rest).sum(axis=1))
        Gn = np.hstack([kept, boxed])
        Gn = Gn[:, np.any(Gn != 0.0, axis=0)]
        return Zonotope._trusted(self._c, Gn)

    # ------------------------------------------------------------------ geometry
    def polygon_vertices(self, dims: Sequence[int] = (0, 1)) -> FloatArray:
        """Vertices (counter-clockwise) of the 2-D projection onto ``dims``. Exact."""
        idx = _check_dims(dims, self.dim, "Zonotope.polygon_vertices")
        if len(idx) != 2:
            raise InvalidInputError(
                f"Zonotope.polygon_vertices: expected 2 dims, got {len(idx)}"
            )
        c = self._c[idx]
        G = self._G[idx, :]
        G = G[:, np.linalg.norm(G, axis=0) > 0.0]
        if G.shape[1] == 0:
            return c.reshape(1, 2)
        # orient every generator into the upper half plane, sort by angle
        flip = (G[1] < 0) | ((G[1] == 0) & (G[0] < 0))
        G = np.where(flip, -G, G)
        ang = np.arctan2(G[1], G[0])
        G = G[:, np.argsort(ang, kind="stable")]
        start = c - G.sum(axis=1)  # lowest point
        steps = np.hstack([2 * G, -2 * G])
        verts = start + np.cumsum(steps, axis=1).T
        verts = np.vstack([start, verts[:-1]])
        return verts

    def to_polygon(self, dims: Sequence[int] = (0, 1)) -> Any:
        """The 2-D projection onto ``dims`` as a ``shapely.geometry.Polygon``. Exact (a
        degenerate projection gives a zero-area polygon, a line or a point buffer-free)."""
        from shapely.geometry import LineString, Point, Polygon

        verts = self.polygon_vertices(dims)
        if verts.shape[0] == 1:
            return Point(verts[0])
        if verts.shape[0] < 3:
            return LineString(verts)
        poly = Polygon(verts)
        if poly.area == 0.0:
            return LineString(verts)
        return poly


class Interval(Zonotope):
    """An axis-aligned box ``[lower, upper]``: a zonotope with generators ``diag(radius)``.

    Args:
        lower, upper: shape ``(n,)``, finite, ``lower <= upper``.

    Raises:
        InvalidInputError: if some ``lower_i > upper_i`` (a negative width).
    """

    __slots__ = ("_lo", "_hi")

    def __init__(self, lower: Any, upper: Any) -> None:
        lo = as_vector(lower, where="Interval", name="lower")
        hi = as_vector(upper, where="Interval", name="upper", dim=lo.shape[0])
        if np.any(lo > hi):
            bad = np.nonzero(lo > hi)[0].tolist()
            raise InvalidInputError(
                f"Interval: expected lower <= upper, got lower > upper at dims {bad} "
                f"(lower={lo.tolist()}, upper={hi.tolist()})"
            )
        self._set(lo, hi)

    def _set(self, lo: np.ndarray, hi: np.ndarray) -> None:
        lo = np.array(lo, dtype=np.float64)
        hi = np.array(hi, dtype=np.float64)
        c = 0.5 * (lo + hi)
        for a in (lo, hi, c):
            a.setflags(write=False)
        self._lo, self._hi, self._c = lo, hi, c

    def __getattr__(self, name: str) -> Any:
        # the generator matrix ``diag(0.5 * (hi - lo))``, built on first read (most boxes are
        # only ever read as bounds): an unset slot reads as missing, and lands here once
        if name == "_G":
            G = np.diag(0.5 * (self._hi - self._lo))
            G.setflags(write=False)
            self._G = G
            return G
        raise AttributeError(f"{type(self).__name__!r} object has no attribute {name!r}")

    @classmethod
    def _from_rows(cls, lo: np.ndarray, hi: np.ndarray) -> tuple[Interval, ...]:
        """One box per row of ``lo``/``hi`` (float64, shape ``(m, n)``, ``lo <= hi``, finite),
        the same boxes as ``_trusted_bounds(lo[i], hi[i])``: its rows (read-only copies of
        the two arrays, so every box's bounds and centre are views into one block)."""
        lo = np.array(lo, dtype=np.float64)
        hi = np.array(hi, dtype=np.float64)
        c = 0.5 * (lo + hi)
        for a in (lo, hi, c):
            a.setflags(write=False)
        out = []
        new = object.__new__
        for i in range(lo.shape[0]):
            box = new(Interval)
            box._lo, box._hi, box._c = lo[i], hi[i], c[i]
            out.append(box)
        return tuple(out)

    @classmethod
    def _trusted_bounds(cls, lo: np.ndarray, hi: np.ndarray) -> Interval:
        box = object.__new__(Interval)
        box._set(lo, hi)
        return box

    @classmethod
    def from_center_radius(cls, center: Any, radius: Any) -> Interval:
        """The box ``center +- radius``; ``radius >= 0``."""
        c = as_vector(center, where="Interval.from_center_radius", name="center")
        r = as_vector(radius, where="Interval.from_center_radius", name="radius", dim=c.shape[0])
        if np.any(r < 0):
            raise InvalidInputError(
                f"Interval.from_center_radius: expected radius >= 0, got {r.tolist()}"
            )
        return cls._trusted_bounds(c - r, c + r)

    @property
    def lower(self) -> FloatArray:
        """Lower bounds, shape ``(n,)``."""
        return self._lo

    @property
    def upper(self) -> FloatArray:
        """Upper bounds, shape ``(n,)``."""
        return self._hi

    @property
    def radius(self) -> FloatArray:
        """Half-widths, shape ``(n,)`` (the generators' diagonal, ``0.5 * (hi - lo)``)."""
        return 0.5 * (self._hi - self._lo)

    def __repr__(self) -> str:
        return f"Interval(lower={self._lo.tolist()}, upper={self._hi.tolist()})"

    def translate(self, vector: Any) -> Interval:
        """``[l + v, u + v]``. Exact."""
        v = as_vector(vector, where="Interval.translate", name="vector", dim=self.dim)
        return Interval._trusted_bounds(self._lo + v, self._hi + v)

    def minkowski_sum(self, other: Zonotope) -> Zonotope:
        """Exact; the sum of two intervals is an interval."""
        if isinstance(other, Interval):
            if other.dim != self.dim:
                raise ShapeError(
                    f"Interval.minkowski_sum: expected a set of dimension {self.dim}, got {other.dim}"
                )
            return Interval._trusted_bounds(self._lo + other._lo, self._hi + other._hi)
        return super().minkowski_sum(other)

    def cartesian_product(self, other: Zonotope) -> Zonotope:
        """Exact; the product of two intervals is an interval."""
        if isinstance(other, Interval):
            return Interval._trusted_bounds(
                np.concatenate([self._lo, other._lo]), np.concatenate([self._hi, other._hi])
            )
        return super().cartesian_product(other)

    def project(self, dims: Sequence[int]) -> Interval:
        """Exact."""
        idx = _check_dims(dims, self.dim, "Interval.project")
        return Interval._trusted_bounds(self._lo[idx], self._hi[idx])

    def interval_hull(self) -> Interval:
        """The box itself. Exact."""
        return self

    def contains_point(self, point: Any, *, tol: float = 1e-9) -> bool:
        """``l <= p <= u`` componentwise (with absolute tolerance ``tol``). Exact."""
        x = as_vector(point, where="Interval.contains_point", name="point", dim=self.dim)
        return bool(np.all(x >= self._lo - tol) and np.all(x <= self._hi + tol))

    def contains_points(self, points: Any, *, tol: float = 1e-9) -> np.ndarray:
        """Row-wise ``l <= p <= u``. Exact."""
        P = as_matrix(points, where="Interval.contains_points", name="points")
        if P.shape[1] != self.dim:
            raise ShapeError(
                f"Interval.contains_points: expected points with {self.dim} columns, got {P.shape}"
            )
        return np.all((P >= self._lo - tol) & (P <= self._hi + tol), axis=1)

    def vertices(self) -> FloatArray:
        """All ``2^n`` corners of the box (``n <= 16``)."""
        if self.dim > 16:
            raise InvalidInputError(f"Interval.vertices: expected n <= 16, got {self.dim}")
        signs = np.array(list(itertools.product((0, 1), repeat=self.dim)), dtype=bool)
        return np.where(signs, self._hi, self._lo)


def _check_set(value: Any, where: str, name: str) -> Zonotope:
    if not isinstance(value, Zonotope):
        raise InvalidInputError(
            f"{where}: expected {name} to be a reach.Zonotope or reach.Interval, "
            f"got {type(value).__name__}"
        )
    return value


def _check_dims(dims: Sequence[int], n: int, where: str) -> np.ndarray:
    try:
        idx = np.array(list(dims), dtype=np.intp)
    except (TypeError, ValueError):
        raise InvalidInputError(f"{where}: expected a sequence of ints, got {dims!r}") from None
    if idx.ndim != 1 or idx.size == 0 or np.any(idx < 0) or np.any(idx >= n):
        raise InvalidInputError(
            f"{where}: expected dims in range(0, {n}), got {list(dims)!r}"
        )
    if len(set(idx.tolist())) != idx.size:
        raise InvalidInputError(f"{where}: expected distinct dims, got {list(dims)!r}")
    return idx
