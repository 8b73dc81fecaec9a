"""The toolkit's network bounds (rta.learning.crown) against auto_LiRPA, the reference CROWN.

    python benchmarks/crown_vs_lirpa.py [--json PATH]

auto_LiRPA is not a dependency (its only release on PyPI needs torch < 1.13; its source pins
torch < 2.9): install it from source with ``pip install --no-deps`` beside numpy, packaging,
appdirs, tqdm, graphviz and pyyaml, then run this script in that environment (``PYTHONPATH``
with the toolkit's root). Without it, only the toolkit's tiers are reported. For each network
(seeded, torch's default initialisation) and input box: the mean output width of each tier,
the width the samples reach (20,000 uniform points and the corners), whether every sample is
inside, and the time per call on a warm process.
"""

from __future__ import annotations

import argparse
import itertools
import json
import time

import numpy as np
import torch
import torch.nn as nn

from rta.learning import crown as cr

ACTS = {"ReLU": nn.ReLU, "Tanh": nn.Tanh, "Sigmoid": nn.Sigmoid, "LeakyReLU(0.1)": lambda: nn.LeakyReLU(0.1)}
CASES = [  # (name, sizes, activation, box lower, box upper)
    *[(f"4-32-32-2 {a}", (4, 32, 32, 2), a, [-0.5, -0.3, 0.0, -1.0], [0.5, 0.3, 0.4, 1.0]) for a in ACTS],
    (
        "4-100-100-2 ReLU (immrax's vehicle size)",
        (4, 100, 100, 2),
        "ReLU",
        [7.9, 6.9, -2.104, 1.99],
        [8.1, 7.1, -2.084, 2.01],
    ),
]


def _net(sizes: tuple[int, ...], act: str, seed: int = 0) -> nn.Sequential:
    torch.manual_seed(seed)
    mods: list[nn.Module] = []
    for i, (a, b) in enumerate(zip(sizes[:-1], sizes[1:], strict=True)):
        mods.append(nn.Linear(a, b))
        if i < len(sizes) - 2:
            mods.append(ACTS[act]())
    return nn.Sequential(*mods)  # float32, as a policy runs


def _timed(f, repeat: int = 5) -> tuple[object, float]:
    f()
    t0 = time.perf_counter()
    for _ in range(repeat):
        out = f()
    return out, (time.perf_counter() - t0) / repeat


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json", default=None)
    args = ap.parse_args(argv)
    try:
        from auto_LiRPA import BoundedModule, BoundedTensor, PerturbationLpNorm
    except ImportError:
        BoundedModule = None  # noqa: N806
    rows = []
    for name, sizes, act, lo, hi in CASES:
        net = _net(sizes, act)
        lo_a, hi_a = np.array(lo), np.array(hi)
        rng = np.random.default_rng(0)
        X = np.vstack(
            [rng.uniform(lo_a, hi_a, size=(20000, 4)), np.array(list(itertools.product(*zip(lo, hi, strict=True))))]
        )
        with torch.no_grad():
            Y = net(torch.as_tensor(X, dtype=torch.float32)).double().numpy()
        row = {"network": name, "sampled_width": float(np.mean(Y.max(0) - Y.min(0))), "tiers": {}}
        layers = cr.layers_of(net)
        for m in cr.METHODS:
            (a, b), dt = _timed(lambda m=m, ly=layers, lo=lo_a, hi=hi_a: cr.bound(ly, lo, hi, m))
            row["tiers"][f"ours {m}"] = {"width": float(np.mean(b - a)), "ms": round(1e3 * dt, 2),
                                         "contains": bool(np.all(Y >= a - 1e-9) and np.all(Y <= b + 1e-9))}
        if BoundedModule is not None:
            f32 = torch.float32
            x0 = torch.as_tensor(0.5 * (lo_a + hi_a), dtype=f32)[None]
            bm = BoundedModule(net, torch.zeros_like(x0), device="cpu")
            xt = BoundedTensor(x0, PerturbationLpNorm(norm=np.inf, x_L=torch.as_tensor(lo_a, dtype=f32)[None],
                                                          x_U=torch.as_tensor(hi_a, dtype=f32)[None]))
            for m in ("IBP", "CROWN", "alpha-CROWN"):
                if m == "alpha-CROWN":
                    bm.set_bound_opts({"optimize_bound_args": {"iteration": 20, "lr_alpha": 0.1}})
                (a, b), dt = _timed(lambda m=m, bm=bm, xt=xt: tuple(t.detach().double().numpy()[0]
                                                                     for t in bm.compute_bounds(x=(xt,), method=m)),
                                    repeat=1 if m == "alpha-CROWN" else 5)
                row["tiers"][f"auto_LiRPA {m}"] = {"width": float(np.mean(b - a)), "ms": round(1e3 * dt, 2),
                                                   "contains": bool(np.all(Y >= a - 1e-9) and np.all(Y <= b + 1e-9))}
        rows.append(row)
        print(f"{name}: sampled {row['sampled_width']:.4f}; "
              + "; ".join(f"{k} {v['width']:.4f} ({v['ms']} ms{'' if v['contains'] else ', MISSES SAMPLES'})"
                          for k, v in row["tiers"].items()), flush=True)
    if args.json:
        with open(args.json, "w") as f:
            json.dump({"rows": rows, "auto_lirpa": BoundedModule is not None}, f, indent=1)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
