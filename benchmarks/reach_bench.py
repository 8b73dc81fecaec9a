"""Tightness and speed of ``reach.reach_bicycle`` against sampled trajectories and a box baseline.

For each case: trajectories of highway-env's bicycle — every initial-box vertex with every
sequence of bang-bang inputs (one corner of the input box per period) when there are at most
2^20 such runs (B8: 16 x 4^8 = 1,048,576), else 5,000 random ones — plus uniform samples
(to 10,000 in all, and at least 5,000); the computed set at the last sub-step, and two measures:

* directional width ratio: for 2,000 random unit directions in coordinates scaled by the
  sampled extent of each dimension, (width of the set along d) / (width of the samples);
  median and maximum;
* (x, y) area ratio: area of the set's (x, y) projection / area of the samples' convex hull.

The extremes of a long horizon come from runs that hold one corner for many periods; random
corner sequences rarely do (for B8 their hull has 0.85 times the area of the all-vertex hull),
so the reference holds every vertex run where that is feasible.

Beside the zonotope, the Taylor-model sets of ``reach.reach_bicycle_taylor`` (``taylor``, one
entry per degree): its area is that of the convex outer polygon of 64 support bounds, its
directional ratio uses the first ``--taylor-directions`` of the 2,000 directions (each needs
two branch-and-bound support bounds), and its time is the propagation's (the polygon's is
reported apart).

With input splitting the merged zonotope is reported, and beside it (``union_of_pieces``) the
union of the split runs' sets (``Flowpipe.piece_sets``), a sound non-convex enclosure: its
area may fall below the samples' convex hull.

The baseline is a plain interval (box) propagation of the same Euler map, in the same run.
Time is the median of repeated runs. Prints JSON (and writes it with ``--json PATH``).

    python benchmarks/reach_bench.py [--json out.json] [--repeats 30]
"""

from __future__ import annotations

import argparse
import itertools
import json
import math
import platform
import sys
import time
from typing import Any

import numpy as np
from scipy.spatial import ConvexHull

from reach import BicycleParams, Interval, reach_bicycle, reach_bicycle_taylor
from reach.interval_arith import icos, imul, isin

N_TRAJ = 10_000
N_DIRS = 2_000
MAX_VERTEX_RUNS = 2 ** 20


def simulate_batch(x0: np.ndarray, U: np.ndarray, substeps: int, dt: float, p: BicycleParams) -> np.ndarray:
    """Vectorised ``Vehicle.step`` (same element-wise operations): x0 (m, 4), U (m, periods, 2)."""
    s = x0.copy()
    for k in range(U.shape[1]):
        acc = U[:, k, 0].copy()  # the stored action, clipped in place over the period
        d = np.clip(U[:, k, 1], -p.steering_max_rad, p.steering_max_rad)
        for _ in range(substeps):
            hi = s[:, 3] > p.max_speed_mps
            lo = (~hi) & (s[:, 3] < p.min_speed_mps)
            acc[hi] = np.minimum(acc[hi], 1.0 * (p.max_speed_mps - s[hi, 3]))
            acc[lo] = np.maximum(acc[lo], 1.0 * (p.min_speed_mps - s[lo, 3]))
            beta = np.arctan(1 / 2 * np.tan(d))
            vx = s[:, 3] * np.cos(s[:, 2] + beta)
            vy = s[:, 3] * np.sin(s[:, 2] + beta)
            s[:, 0] = s[:, 0] + vx * dt
            s[:, 1] = s[:, 1] + vy * dt
            s[:, 2] = s[:, 2] + s[:, 3] * np.sin(beta) / (p.length_m / 2) * dt
            s[:, 3] = s[:, 3] + acc * dt
    return s


def sample_final_states(
    init: Interval, u: Interval, periods: int, substeps: int, dt: float, p: BicycleParams, seed: int = 0
) -> np.ndarray:
    rng = np.random.default_rng(seed)
    verts = init.vertices()
    ucorners = u.vertices()
    combos_total = len(verts) * len(ucorners) ** periods
    if combos_total <= MAX_VERTEX_RUNS:
        idx = np.array(list(itertools.product(range(len(ucorners)), repeat=periods)), dtype=np.int64).reshape(
            -1, periods
        )
        X0 = np.repeat(verts, len(idx), axis=0)
        U = np.tile(ucorners[idx], (len(verts), 1, 1))
    else:
        n_vertex = N_TRAJ // 2
        X0 = verts[rng.integers(len(verts), size=n_vertex)]
        U = ucorners[rng.integers(len(ucorners), size=(n_vertex, periods))]
    n_uni = max(N_TRAJ - len(X0), N_TRAJ // 2)
    X0u = rng.uniform(init.lower, init.upper, size=(n_uni, 4))
    Uu = rng.uniform(u.lower, u.upper, size=(n_uni, periods, 2))
    return simulate_batch(np.vstack([X0, X0u]), np.concatenate([U, Uu]), substeps, dt, p)


def extreme_samples(S: np.ndarray) -> np.ndarray:
    """The samples on their 4-D convex hull: the widths along any direction and the
    containment in a convex set depend on these alone."""
    if len(S) <= 20_000:
        return S
    return S[ConvexHull(S).vertices]


def sample_widths(S: np.ndarray, W: np.ndarray, chunk: int = 20_000) -> np.ndarray:
    hi = np.full(len(W), -np.inf)
    lo = np.full(len(W), np.inf)
    for k in range(0, len(S), chunk):
        proj = S[k:k + chunk] @ W.T
        hi = np.maximum(hi, proj.max(axis=0))
        lo = np.minimum(lo, proj.min(axis=0))
    return hi - lo


def scaled_directions(S: np.ndarray, rng: np.random.Generator, n: int = N_DIRS) -> np.ndarray:
    ext = S.max(axis=0) - S.min(axis=0)
    ext = np.where(ext > 0, ext, 1.0)
    D = rng.normal(size=(n, 4))
    D /= np.linalg.norm(D, axis=1, keepdims=True)
    return D / ext  # direction in original coordinates


def box_propagation(init: Interval, u: Interval, periods: int, substeps: int, dt: float, p: BicycleParams) -> Interval:
    """Natural interval extension of the Euler map (the baseline)."""
    lo, hi = init.lower.copy(), init.upper.copy()
    b_lo = math.atan(0.5 * math.tan(max(u.lower[1], -p.steering_max_rad)))
    b_hi = math.atan(0.5 * math.tan(min(u.upper[1], p.steering_max_rad)))
    a_i = (float(u.lower[0]), float(u.upper[0]))
    b_i = (b_lo, b_hi)
    lr = p.lr_m
    for j in range(periods * substeps):
        if j % substeps == 0:
            a_i = (float(u.lower[0]), float(u.upper[0]))  # the stored action, per period
        v_i = (lo[3], hi[3])
        th_i = (lo[2] + b_lo, hi[2] + b_hi)
        vx = imul(v_i, icos(th_i))
        vy = imul(v_i, isin(th_i))
        w = imul(v_i, isin(b_i))
        if hi[3] > p.max_speed_mps:
            a_i = (min(a_i[0], p.max_speed_mps - hi[3]), a_i[1])
        if lo[3] < p.min_speed_mps:
            a_i = (a_i[0], max(a_i[1], p.min_speed_mps - lo[3]))
        lo = lo + dt * np.array([vx[0], vy[0], w[0] / lr, a_i[0]])
        hi = hi + dt * np.array([vx[1], vy[1], w[1] / lr, a_i[1]])
    return Interval(lo, hi)


def union_measures(pieces: list[Any], S: np.ndarray, rng: np.random.Generator) -> dict[str, float]:
    """The same measures for the union of the split runs' sets (``Flowpipe.piece_sets``): the
    support of a union is the largest support; its (x, y) area is the area of the union of
    the projections. The union is not convex, so its area may be below the samples' hull."""
    from shapely.ops import unary_union

    W = scaled_directions(S, rng)
    set_w = np.max([Z.support_many(W) for Z in pieces], axis=0) + np.max([Z.support_many(-W) for Z in pieces], axis=0)
    ratio = set_w / sample_widths(S, W)
    hull = ConvexHull(S[:, :2])
    area = unary_union([Z.to_polygon((0, 1)) for Z in pieces]).area
    return {"directional_ratio_median": float(np.median(ratio)), "directional_ratio_max": float(np.max(ratio)),
            "area_ratio": float(area / hull.volume)}


def measures(Z: Any, S: np.ndarray, rng: np.random.Generator) -> dict[str, float]:
    W = scaled_directions(S, rng)
    set_w = Z.support_many(W) + Z.support_many(-W)
    ratio = set_w / sample_widths(S, W)
    hull = ConvexHull(S[:, :2])
    area = Z.to_polygon((0, 1)).area
    return {
        "directional_ratio_median": float(np.median(ratio)),
        "directional_ratio_max": float(np.max(ratio)),
        "area_ratio": float(area / hull.volume),
    }


CASES: dict[str, dict[str, Any]] = {
    "A": {"u": ([1.0, 0.02], [0.1, 0.005]), "periods": 4, "splits": 1,
          "targets": {"directional_ratio_max": 1.15, "area_ratio": 1.10, "time_ms": 2.0}},
    "B": {"u": ([0.0, 0.0], [2.0, 0.05]), "periods": 4, "splits": 1,
          "targets": {"directional_ratio_max": 1.5, "area_ratio": 1.25}},
    "B8": {"u": ([0.0, 0.0], [2.0, 0.05]), "periods": 8, "splits": 1,
           "targets": {"directional_ratio_max": 2.0, "area_ratio": 1.5}},
    "C": {"u": ([0.0, 0.0], [5.0, math.pi / 6]), "periods": 1, "splits": (2, 20),
          "targets": {"directional_ratio_max": 2.0, "area_ratio": 1.3}},
    # B with the steering split in 3 per period (81 runs): the merged zonotope and the union
    "B-split": {"u": ([0.0, 0.0], [2.0, 0.05]), "periods": 4, "splits": (1, 3),
                "targets": {"directional_ratio_max": 1.5, "area_ratio": 1.25}},
}


def taylor_measures(init: Interval, u: Interval, periods: int, p: BicycleParams, S: np.ndarray, degree: int,
                    n_dirs: int, repeats: int) -> dict[str, Any]:
    """The measures for ``reach_bicycle_taylor`` at ``degree``: directional widths from
    branch-and-bound support bounds along the first ``n_dirs`` directions, the (x, y) area of
    the outer polygon of 64 support bounds, and whether every sample lies inside both."""
    fp = reach_bicycle_taylor(init, u, periods, params=p, degree=degree)
    times = []
    for _ in range(max(1, repeats // 10)):
        t0 = time.perf_counter()
        reach_bicycle_taylor(init, u, periods, params=p, degree=degree)
        times.append(time.perf_counter() - t0)
    F = fp.final_set
    W = scaled_directions(S, np.random.default_rng(1))[:n_dirs]
    t0 = time.perf_counter()
    up = np.array([F.support_upper(w, max_boxes=100).upper for w in W])
    dn = np.array([F.support_upper(-w, max_boxes=100).upper for w in W])
    t_dirs = time.perf_counter() - t0
    proj = S @ W.T
    ratio = (up + dn) / (proj.max(axis=0) - proj.min(axis=0))
    escapes_dirs = int(np.sum(proj.max(axis=0) > up + 1e-9) + np.sum(-proj.min(axis=0) > dn + 1e-9))
    t0 = time.perf_counter()
    poly = F.outer_polygon((0, 1), directions=64, max_boxes=200)
    t_poly = time.perf_counter() - t0
    from shapely import contains_xy

    hull = ConvexHull(S[:, :2])
    outside = int((~contains_xy(poly.buffer(1e-9), S[hull.vertices, 0], S[hull.vertices, 1])).sum())
    return {
        "degree": degree,
        "factors": fp.factors,
        "monomials": F.basis.size,
        "directions": int(n_dirs),
        "directional_ratio_median": float(np.median(ratio)),
        "directional_ratio_max": float(np.max(ratio)),
        "directional_ratio_min": float(np.min(ratio)),
        "area_ratio": float(poly.area / hull.volume),
        "remainder_xy": [float(F._rem[0, 1] - F._rem[0, 0]) / 2, float(F._rem[1, 1] - F._rem[1, 0]) / 2],
        "escapes_support": escapes_dirs,
        "escapes_polygon": outside,
        "time_ms": 1e3 * float(np.median(times)),
        "support_bounds_s": t_dirs,
        "polygon_s": t_poly,
    }


def run_case(name: str, spec: dict[str, Any], repeats: int, taylor_degrees: tuple[int, ...] = (3, 4),
             taylor_dirs: int = 100) -> dict[str, Any]:
    p = BicycleParams.table2()
    init = Interval.from_center_radius([0.0, 0.0, 0.0, 20.0], [0.5, 0.2, 0.02, 0.5])
    u = Interval.from_center_radius(*spec["u"])
    periods, substeps = spec["periods"], 5
    dt = 0.5 / substeps
    kwargs = {"params": p, "input_splits": spec["splits"]}
    fp = reach_bicycle(init, u, periods, **kwargs)
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        reach_bicycle(init, u, periods, **kwargs)
        times.append(time.perf_counter() - t0)
    box = box_propagation(init, u, periods, substeps, dt, p)
    btimes = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        box_propagation(init, u, periods, substeps, dt, p)
        btimes.append(time.perf_counter() - t0)
    S_all = sample_final_states(init, u, periods, substeps, dt, p)
    S = extreme_samples(S_all)
    escapes = int((~fp.final_set.contains_points(S)).sum())
    box_escapes = int((~box.contains_points(S, tol=1e-9)).sum())
    rng = np.random.default_rng(1)
    ours = measures(fp.final_set, S, rng)
    rng = np.random.default_rng(1)
    base = measures(box, S, rng)
    taylor = {str(deg): taylor_measures(init, u, periods, p, S, deg, taylor_dirs, repeats) for deg in taylor_degrees}
    union = None
    if fp.piece_sets is not None:
        union = union_measures(fp.piece_sets[-1], S_all, np.random.default_rng(1))
        inside = np.zeros(len(S_all), dtype=bool)
        for Z in fp.piece_sets[-1]:
            inside |= Z.contains_points(S_all)
        union["escapes"] = int((~inside).sum())
        union["targets_met"] = {k: union[k] <= v for k, v in spec["targets"].items() if k in union}
    ours["time_ms"] = 1e3 * float(np.median(times))
    base["time_ms"] = 1e3 * float(np.median(btimes))
    targets = spec["targets"]
    met = {k: ours[k] <= v for k, v in targets.items()}
    return {
        "case": name,
        "input_center": spec["u"][0],
        "input_radius": spec["u"][1],
        "periods": periods,
        "substeps": substeps,
        "input_splits": spec["splits"],
        "generators": fp.final_set.num_generators,
        "samples": int(S_all.shape[0]),
        "samples_on_hull": int(S.shape[0]),
        "all_vertex_runs": len(init.vertices()) * len(u.vertices()) ** periods <= MAX_VERTEX_RUNS,
        "escapes_final_set": escapes,
        "box_escapes_final_set": box_escapes,
        "zonotope": ours,
        "box_baseline": base,
        "union_of_pieces": union,
        "taylor": taylor,
        "targets": targets,
        "targets_met": met,
        "beats_box": {
            "directional_ratio_max": ours["directional_ratio_max"] < base["directional_ratio_max"],
            "area_ratio": ours["area_ratio"] < base["area_ratio"],
        },
    }


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json", default=None, help="also write the JSON here")
    ap.add_argument("--repeats", type=int, default=30)
    ap.add_argument("--cases", default="A,B,B8,C,B-split")
    ap.add_argument("--taylor-degrees", default="3,4", help="degrees of the Taylor-model runs ('' for none)")
    ap.add_argument(
        "--taylor-directions", type=int, default=100, help="directions of the Taylor-model directional ratio"
    )
    args = ap.parse_args(argv)
    degrees = tuple(int(d) for d in args.taylor_degrees.split(",") if d.strip())
    results = []
    for c in args.cases.split(","):
        print(f"case {c} ...", file=sys.stderr, flush=True)
        results.append(run_case(c, CASES[c], args.repeats, degrees, args.taylor_directions))
    out = {
        "benchmark": "reach_bench",
        "python": sys.version.split()[0],
        "machine": platform.machine(),
        "cases": results,
    }
    text = json.dumps(out, indent=2)
    print(text)
    if args.json:
        with open(args.json, "w") as fh:
            fh.write(text + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
