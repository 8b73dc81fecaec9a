"""Zonotope order reduction, and the merge of input-split runs into one set per sub-step.

:func:`_reduce_raw` (Girard's reduction on raw arrays), :func:`_merge_template` (an enclosing
zonotope of several runs' sets: a template of facet normals and the dominant generators of the
middle piece), :func:`_split_box` (an input box cut into pieces for ``input_splits``).
"""

from __future__ import annotations

import itertools
import math

import numpy as np

from reach.sets.zonotope import Interval, Zonotope
from reach.solve.substep import _ABS_MARGIN, _REL_MARGIN

_TEMPLATE_GENERATORS = 3  # dominant generators of the middle piece in the merge template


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
    # the kept generators: the ``keep`` highest scores, ties by index (a stable sort), in their
    # original order — one choice whatever the sort's implementation (numpy's or the
    # compiled kernel's, ``reach.solve.kernels._reduce_f_kernel``)
    idx = np.sort(np.argsort(-score, kind="stable")[:keep]) if keep < p else np.arange(p)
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
