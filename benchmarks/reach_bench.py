"""Tightness and speed of ``reach.reach_bicycle`` against sampled trajectories and a box baseline.

For each case: 10,000 trajectories of highway-env's bicycle (every initial-box vertex with
bang-bang inputs per period, plus uniform samples), the computed set at the last sub-step,
and two measures:

* directional width ratio: for 2,000 random unit directions in coordinates scaled by the
  sampled extent of each dimension, (width of the set along d) / (width of the samples);
  median and maximum;
* (x, y) area ratio: area of the set's (x, y) projection / area of the samples' convex hull.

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

from reach import BicycleParams, Interval, reach_bicycle
from reach.interval_arith import icos, imul, isin

N_TRAJ = 10_000
N_DIRS = 2_000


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


def sample_final_states(init: Interval, u: Interval, periods: int, substeps: int, dt: float, p: BicycleParams, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    verts = init.vertices()
    ucorners = u.vertices()
    combos_total = len(verts) * len(ucorners) ** periods
    n_vertex = min(combos_total, N_TRAJ // 2)
    if combos_total <= n_vertex:
        combos = list(itertools.product(range(len(verts)), *[range(len(ucorners))] * periods))
    else:
        combos = [
            (int(rng.integers(len(verts))), *map(int, rng.integers(len(ucorners), size=periods)))
            for _ in range(n_vertex)
        ]
    X0 = np.array([verts[c[0]] for c in combos])
    U = np.array([[ucorners[i] for i in c[1:]] for c in combos])
    n_uni = N_TRAJ - len(combos)
    X0u = rng.uniform(init.lower, init.upper, size=(n_uni, 4))
    Uu = rng.uniform(u.lower, u.upper, size=(n_uni, periods, 2))
    return simulate_batch(np.vstack([X0, X0u]), np.concatenate([U, Uu]), substeps, dt, p)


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

    ext = S.max(axis=0) - S.min(axis=0)
    ext = np.where(ext > 0, ext, 1.0)
    D = rng.normal(size=(N_DIRS, 4))
    D /= np.linalg.norm(D, axis=1, keepdims=True)
    W = D / ext
    set_w = np.max([Z.support_many(W) for Z in pieces], axis=0) + np.max([Z.support_many(-W) for Z in pieces], axis=0)
    proj = S @ W.T
    ratio = set_w / (proj.max(axis=0) - proj.min(axis=0))
    hull = ConvexHull(S[:, :2])
    area = unary_union([Z.to_polygon((0, 1)) for Z in pieces]).area
    return {"directional_ratio_median": float(np.median(ratio)), "directional_ratio_max": float(np.max(ratio)),
            "area_ratio": float(area / hull.volume)}


def measures(Z: Any, S: np.ndarray, rng: np.random.Generator) -> dict[str, float]:
    ext = S.max(axis=0) - S.min(axis=0)
    ext = np.where(ext > 0, ext, 1.0)
    D = rng.normal(size=(N_DIRS, 4))
    D /= np.linalg.norm(D, axis=1, keepdims=True)
    W = D / ext  # direction in original coordinates
    set_w = Z.support_many(W) + Z.support_many(-W)
    proj = S @ W.T
    samp_w = proj.max(axis=0) - proj.min(axis=0)
    ratio = set_w / samp_w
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


def run_case(name: str, spec: dict[str, Any], repeats: int) -> dict[str, Any]:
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
    S = sample_final_states(init, u, periods, substeps, dt, p)
    escapes = int((~fp.final_set.contains_points(S)).sum())
    box_escapes = int((~box.contains_points(S, tol=1e-9)).sum())
    rng = np.random.default_rng(1)
    ours = measures(fp.final_set, S, rng)
    rng = np.random.default_rng(1)
    base = measures(box, S, rng)
    union = None
    if fp.piece_sets is not None:
        union = union_measures(fp.piece_sets[-1], S, np.random.default_rng(1))
        inside = np.zeros(len(S), dtype=bool)
        for Z in fp.piece_sets[-1]:
            inside |= Z.contains_points(S)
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
        "samples": int(S.shape[0]),
        "escapes_final_set": escapes,
        "box_escapes_final_set": box_escapes,
        "zonotope": ours,
        "box_baseline": base,
        "union_of_pieces": union,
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
    args = ap.parse_args(argv)
    results = [run_case(c, CASES[c], args.repeats) for c in args.cases.split(",")]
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
