"""A user's own MLP policy: train it on the Table II scenario, bound it, verify it, drive it.

    python examples/train_mlp_policy.py [OUT_DIR] [--episodes N] [--epochs N]

1. **Data** (about a minute): ORCA-Drive drives Table II episodes in highway-env; every step
   records the declared observation (``rta.learning.mlp_policy.Observation``: speed, offset
   from the target lane, heading, gap and closing speed to the leader) and ORCA-Drive's
   command as a normalised action. The executed command is ORCA-Drive's plus noise, so the
   data also covers states ORCA-Drive alone would not visit (DAgger-style).
2. **Training** (seconds): a 5-32-32-2 tanh MLP by behaviour cloning (Adam, mean squared
   error), saved weights-only as ``OUT_DIR/policy.pt`` with its description
   ``policy.pt.json``.
3. **Bound**: its ``command_set`` over a world set with measurement error, by IBP, DeepZ and
   CROWN, beside the commands of 2,000 sampled worlds.
4. **Verify**: ``simplex-drive verify --controller OUT_DIR/policy.pt --obligation PO4`` over a
   leader region — the policy as the AC, its bound (CROWN) inside the reachable sets.
5. **Drive**: two Table II episodes of Simplex-Drive with it as the AC
   (``simplex-drive evaluate --advanced OUT_DIR/policy.pt`` does the same for more seeds).
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time
from pathlib import Path

import numpy as np


def collect(episodes: int, steps: int, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    from rta.controllers import ActuatorLimits, OrcaDrive
    from rta.highway import make_env
    from rta.highway.adapter import world_from_env
    from rta.learning.mlp_policy import Observation

    obs_map, lim, orca = Observation(), ActuatorLimits(), OrcaDrive()
    rng = np.random.default_rng(seed)
    X, Y = [], []
    for ep in range(episodes):
        env = make_env((1.0, 1.5, 2.0)[ep % 3], seed=1000 + ep)
        orca.reset()
        noise = (1.5, 0.05) if ep % 2 else (0.0, 0.0)
        for _ in range(steps):
            w = world_from_env(env)
            a, s = orca.command(w)
            X.append(obs_map.observe(w))
            Y.append(lim.to_action(a, s))
            na, ns = rng.uniform(-1, 1, 2) * noise
            cmd = (float(np.clip(a + na, lim.accel_min_mps2, lim.accel_max_mps2)),
                   float(np.clip(s + ns, -lim.steering_max_rad, lim.steering_max_rad)))
            _, _, term, trunc, _ = env.step(lim.to_action(*cmd))
            if term or trunc:
                break
        env.close()
    return np.asarray(X, dtype=np.float32), np.asarray(Y, dtype=np.float32)


def train(X: np.ndarray, Y: np.ndarray, epochs: int, seed: int = 0):
    import torch

    from rta.learning.mlp_policy import MLPPolicy

    torch.manual_seed(seed)
    pol = MLPPolicy.create([X.shape[1], 32, 32, 2], "tanh", name="bc-orca")
    opt = torch.optim.Adam(pol.network.parameters(), lr=3e-3)
    Xt, Yt = torch.as_tensor(X), torch.as_tensor(Y)
    for ep in range(epochs):
        perm = torch.randperm(len(Xt))
        for i in range(0, len(Xt), 256):
            idx = perm[i:i + 256]
            loss = torch.mean((pol.network(Xt[idx]) - Yt[idx]) ** 2)
            opt.zero_grad()
            loss.backward()
            opt.step()
        if ep % max(epochs // 5, 1) == 0 or ep == epochs - 1:
            with torch.no_grad():
                full = float(torch.mean((pol.network(Xt) - Yt) ** 2))
            print(f"  epoch {ep:4d}: mean squared error {full:.4f}", flush=True)
    return pol


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("out", nargs="?", default="out/mlp_policy")
    ap.add_argument("--episodes", type=int, default=12)
    ap.add_argument("--steps", type=int, default=80)
    ap.add_argument("--epochs", type=int, default=150)
    ap.add_argument("--skip-verify", action="store_true")
    args = ap.parse_args(argv)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)

    t0 = time.perf_counter()
    print(f"1. collecting {args.episodes} episodes of ORCA-Drive (noisy half of them) ...", flush=True)
    X, Y = collect(args.episodes, args.steps)
    print(f"   {len(X)} samples in {time.perf_counter() - t0:.0f} s", flush=True)
    t1 = time.perf_counter()
    print("2. behaviour cloning:", flush=True)
    pol = train(X, Y, args.epochs)
    path = pol.save(out / "policy.pt")
    print(f"   saved {path} (+ .json) in {time.perf_counter() - t1:.0f} s", flush=True)

    from rta.world import VehicleState, WorldSet, WorldState

    print("3. its bound over a world set (leader 30 m ahead at 12 m/s, ego 15 m/s, errors 0.3 m / 0.3 m/s):")
    w = WorldState(VehicleState(0.0, 4.0, 0.0, 15.0, lane=1), (VehicleState(35.0, 4.0, 0.0, 12.0, lane=1),))
    ws = WorldSet.around(w, position_m=0.3, heading_rad=0.01, speed_mps=0.3)
    rng = np.random.default_rng(0)
    cmds = np.array([pol.command(ws.sample(rng)) for _ in range(2000)])
    print(f"   sampled commands: accel [{cmds[:, 0].min():.3f}, {cmds[:, 0].max():.3f}] m/s², "
          f"steering [{cmds[:, 1].min():.4f}, {cmds[:, 1].max():.4f}] rad")
    for m in ("ibp", "deepz", "crown"):
        pol.method = m
        b = pol.command_set(ws)
        print(f"   {m:5s}: accel [{b.lower[0]:.3f}, {b.upper[0]:.3f}], steering [{b.lower[1]:.4f}, {b.upper[1]:.4f}]")
    pol.method = "crown"
    summary: dict = {"samples": len(X), "weights": str(path)}
    if not args.skip_verify:
        region = out / "region.json"
        region.write_text(json.dumps({"kind": "leader", "gap_m": [0.0, 60.0, 6], "rel_speed_mps": [-5.0, 10.0, 3],
                                      "ego_speed_mps": 15.0}) + "\n")
        print(
            "4. simplex-drive verify --obligation PO4 (the policy as the AC, k = 1, through its CROWN bound):",
            flush=True,
        )
        cmd = [sys.executable, "-m", "simplex_drive.cli", "verify", "--controller", str(path), "--obligation", "PO4",
               "--region", str(region), "--samples", "1", "--out", str(out / "verify")]
        r = subprocess.run(cmd, capture_output=True, text=True)
        lines = [ln for ln in r.stdout.splitlines() if ln.startswith("* **PO4")]
        print("   " + (lines[0] if lines else r.stdout[-400:] + r.stderr[-400:]))
        summary["verify_exit"] = r.returncode
    print("5. Simplex-Drive with it as the AC, 2 episodes of 60 steps:", flush=True)
    from rta.evaluation import evaluate

    res = evaluate(f"simplex/{path}", 1.5, 2, seed=0, max_steps=60, horizon_periods=1, progress=False)
    m = res["metrics"]
    print("   " + ", ".join(f"{k} {m[k]:.3g}" for k in sorted(m) if isinstance(m[k], (int, float)))[:600])
    summary["metrics"] = {k: m[k] for k in m if isinstance(m[k], (int, float))}
    (out / "summary.json").write_text(json.dumps(summary, indent=1) + "\n")
    print(f"done in {time.perf_counter() - t0:.0f} s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
