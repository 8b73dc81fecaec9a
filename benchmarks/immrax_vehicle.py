"""Closed-loop reach through a ReLU network, beside immrax on its own vehicle benchmark.

    python benchmarks/immrax_vehicle.py [--immrax-python PATH] [--out DIR] [--mc N]

The benchmark (immrax's "vehicle" example): the kinematic bicycle ``x' = v cos(psi + beta),
y' = v sin(psi + beta), psi' = v sin(beta), v' = u1``, ``beta = arctan(tan(u2) / 2)``, a
4-100-100-2 ReLU network ``u = N(x)``, the initial box centre ``[8, 7, -2pi/3, 2]`` with
half-widths ``[0.1, 0.1, 0.01, 0.01]``, period 0.125 s, 1.5 s (12 periods). Semantics for
both tools: **continuous time, the network evaluated at the start of each period and held**
(sampled-data control). The network is seeded (torch's default initialisation, the last
layer scaled by 0.2 so the steering stays far from ``±pi/2``); both tools get the same
weights (``net.npz``).

* **ours**: ``reach.reach_bicycle(integration="continuous")`` with ``L = 2`` (``L/2 = 1``),
  the input of each period a :class:`reach.CorrelatedInputSet` from CROWN
  (:mod:`rta.learning.crown`) over the state set's box — the midline of CROWN's two linear
  bounds applied to the state's generators, their gap as the input's own term; with and
  without a partition of the initial box into 2 per axis (16 boxes).
* **immrax** (``--immrax-python``: a Python with immrax and JAX, e.g. a venv with
  ``pip install immrax``): ``benchmarks/immrax_side/run_immrax.py`` in that interpreter, the
  held-control setting built from immrax's parts (CROWN bound at the period start, its
  mixed-Jacobian embedding integrated by Tsit5), and immrax's own example settings (the
  network composed continuously, Euler or Tsit5: another semantics, labelled so).
* **reference**: the exact held-control solutions from the corners and ``--mc`` uniform initial
  states (RK4, 200 sub-steps a period, float64): each method's box at every period must
  contain them; widths are reported as ratios to their hull at t = 1.5 s.

Writes ``DIR/immrax_vehicle.json`` and prints the table of ``docs/immrax_comparison.md``.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
DT, STEPS = 0.125, 12
X0_C = np.array([8.0, 7.0, -2.0 * np.pi / 3.0, 2.0])
X0_R = np.array([0.1, 0.1, 0.01, 0.01])


def make_net(seed: int = 0) -> dict[str, np.ndarray]:
    """Seeded 4-100-100-2 weights: uniform in ``±1/sqrt(fan_in)`` (torch's Linear default), the
    last layer times 0.2."""
    rng = np.random.default_rng(seed)

    def lin(i: int, o: int) -> tuple[np.ndarray, np.ndarray]:
        k = 1.0 / np.sqrt(i)
        return rng.uniform(-k, k, (o, i)), rng.uniform(-k, k, (o,))

    (W1, b1), (W2, b2), (W3, b3) = lin(4, 100), lin(100, 100), lin(100, 2)
    return {"W1": W1, "b1": b1, "W2": W2, "b2": b2, "W3": 0.2 * W3, "b3": 0.2 * b3}


def net_np(w: dict[str, np.ndarray], x: np.ndarray) -> np.ndarray:
    h = np.maximum(x @ w["W1"].T + w["b1"], 0.0)
    h = np.maximum(h @ w["W2"].T + w["b2"], 0.0)
    return h @ w["W3"].T + w["b3"]


def reference(w: dict[str, np.ndarray], n: int, seed: int = 0, sub: int = 200) -> np.ndarray:
    """``(STEPS + 1, samples, 4)``: held-control solutions from the corners and ``n`` points."""
    rng = np.random.default_rng(seed)
    corners = np.array(np.meshgrid(*[[-1.0, 1.0]] * 4)).reshape(4, -1).T
    x = X0_C + X0_R * np.vstack([corners, rng.uniform(-1.0, 1.0, (n, 4))])

    def f(x: np.ndarray, u: np.ndarray) -> np.ndarray:
        beta = np.arctan(np.tan(u[:, 1]) / 2.0)
        return np.stack(
            [x[:, 3] * np.cos(x[:, 2] + beta), x[:, 3] * np.sin(x[:, 2] + beta), x[:, 3] * np.sin(beta), u[:, 0]], 1
        )

    out, h = [x.copy()], DT / sub
    for _ in range(STEPS):
        u = net_np(w, x)
        for _ in range(sub):
            k1 = f(x, u)
            k2 = f(x + 0.5 * h * k1, u)
            k3 = f(x + 0.5 * h * k2, u)
            k4 = f(x + h * k3, u)
            x = x + h / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
        out.append(x.copy())
    return np.stack(out)


def ours(w: dict[str, np.ndarray], splits: int, substeps: int) -> tuple[np.ndarray, np.ndarray, float]:
    """Per-period boxes ``(lower, upper)`` of shape ``(STEPS + 1, 4)`` (hull over the pieces)
    and the wall time."""
    from reach import BicycleParams, CorrelatedInputSet, Interval, Zonotope, reach_bicycle
    from rta.learning import crown
    from rta.learning.crown import Layer

    layers = [Layer("linear", w["W1"], w["b1"]), Layer("relu"), Layer("linear", w["W2"], w["b2"]), Layer("relu"),
              Layer("linear", w["W3"], w["b3"])]
    params = BicycleParams(length_m=2.0, width_m=1.0, min_speed_mps=-100.0, max_speed_mps=100.0, accel_min_mps2=-100.0,
                           accel_max_mps2=100.0, steering_max_rad=1.5)

    def inputs(period: int, S: Zonotope) -> CorrelatedInputSet:
        return crown.state_feedback_input(layers, S)

    grids = [np.linspace(-1.0, 1.0, splits + 1)] * 4
    t0 = time.perf_counter()
    los, his = [], []
    for idx in np.ndindex(*(splits,) * 4):
        lo = X0_C + X0_R * np.array([grids[d][idx[d]] for d in range(4)])
        hi = X0_C + X0_R * np.array([grids[d][idx[d] + 1] for d in range(4)])
        fp = reach_bicycle(Interval(lo, hi), inputs, STEPS, policy_period_s=DT, substeps=substeps, params=params,
                           integration="continuous", order=20.0)
        hs = [fp.step_sets[k * substeps].interval_hull() for k in range(STEPS + 1)]
        los.append([np.asarray(z.lower) for z in hs])
        his.append([np.asarray(z.upper) for z in hs])
    wall = time.perf_counter() - t0
    return np.min(np.array(los), axis=0), np.max(np.array(his), axis=0), wall


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--immrax-python", default=None, help="a Python with immrax installed (default: ours only)")
    ap.add_argument("--out", default="out/immrax_vehicle")
    ap.add_argument("--mc", type=int, default=2000)
    ap.add_argument("--substeps", type=int, default=4, help="our sub-steps per 0.125 s period")
    args = ap.parse_args(argv)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    w = make_net()
    np.savez(out / "net.npz", **w)
    ref = reference(w, args.mc)
    ref_lo, ref_hi = ref.min(axis=1), ref.max(axis=1)
    width_ref = ref_hi[-1] - ref_lo[-1]
    rows: dict[str, dict] = {}

    def record(
        name: str, lo: np.ndarray, hi: np.ndarray, per_step_s: float, semantics: str, first_s: float | None = None
    ) -> None:
        finite = bool(np.all(np.isfinite(lo)) and np.all(np.isfinite(hi)))
        miss = (
            float(np.max(np.maximum(lo[:, None, :] - ref, 0) + np.maximum(ref - hi[:, None, :], 0)))
            if finite
            else float("inf")
        )
        rows[name] = {"semantics": semantics, "final_lower": lo[-1].tolist(), "final_upper": hi[-1].tolist(),
                      "width_ratio": ((hi[-1] - lo[-1]) / width_ref).tolist() if finite else None,
                      "per_step_ms": round(1e3 * per_step_s, 3), "first_call_s": first_s,
                      "contains_reference": finite and miss <= 1e-9, "largest_miss": miss}

    for splits in (1, 2):
        lo, hi, wall = ours(w, splits, args.substeps)
        record(
            f"ours, {splits**4} box{'es' if splits > 1 else ''}", lo, hi, wall / STEPS, "held control, continuous time"
        )
    if args.immrax_python:
        script = ROOT / "benchmarks" / "immrax_side" / "run_immrax.py"
        r = subprocess.run([args.immrax_python, str(script), str(out / "net.npz"), "--mc", "0", "--partitions", "1,16"],
                           capture_output=True, text=True, timeout=1800)
        if r.returncode != 0:
            print(f"immrax run failed ({r.returncode}): {r.stderr[-1500:]}")
        else:
            im = json.loads(r.stdout.strip().splitlines()[-1])
            (out / "immrax_raw.json").write_text(json.dumps(im, indent=1) + "\n")
            sem = {"zoh_tsit5": "held control, continuous time (Tsit5, no error bound)",
                   "example_euler": "immrax's example: network composed continuously, Euler (another semantics)",
                   "example_tsit5": "immrax's example: network composed continuously, Tsit5 (another semantics)"}
            for key, v in im["results"].items():
                if "error" in v:
                    rows[f"immrax {key}"] = {"semantics": sem.get(key.rsplit("_P", 1)[0], key), "error": v["error"]}
                    continue
                lo, hi = np.array(v["lower_per_step"]), np.array(v["upper_per_step"])
                record(f"immrax {key.rsplit('_P', 1)[0]}, {v['partitions']} box{'es' if v['partitions'] > 1 else ''}",
                       lo, hi, v["warm_per_step_s"], sem.get(key.rsplit("_P", 1)[0], key), round(v["first_call_s"], 2))
            rows["_versions"] = {
                "immrax": im.get("immrax_version"),
                "jax": im.get("jax_version"),
                "dtype": im.get("dtype"),
            }
    result = {
        "reference": {
            "samples": int(ref.shape[1]),
            "final_lower": ref_lo[-1].tolist(),
            "final_upper": ref_hi[-1].tolist(),
        },
        "rows": rows,
    }
    (out / "immrax_vehicle.json").write_text(json.dumps(result, indent=1) + "\n")
    print(
        f"reference hull at t = 1.5 s ({ref.shape[1]} held-control solutions): widths {np.round(width_ref, 4).tolist()}"
    )
    print(
        "| method | semantics | width / sampled hull at 1.5 s (x, y, psi, v) | time per step | contains all solutions |"
    )
    print("|---|---|---|---|---|")
    for name, r in rows.items():
        if name.startswith("_"):
            continue
        if "error" in r:
            print(f"| {name} | {r['semantics']} | error: {r['error'][:80]} | | |")
            continue
        ratio = "NaN" if r["width_ratio"] is None else ", ".join(f"{x:.2f}" for x in r["width_ratio"])
        first = f" (first call {r['first_call_s']} s)" if r.get("first_call_s") else ""
        ok = "yes" if r["contains_reference"] else f"no (misses by {r['largest_miss']:.3g})"
        print(f"| {name} | {r['semantics']} | {ratio} | {r['per_step_ms']} ms{first} | {ok} |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
