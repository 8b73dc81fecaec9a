"""Plot the PPO learning curve from a checkpoint's meta.json.

    python benchmarks/plot_learning_curve.py checkpoints/ppo docs/ppo_learning_curve.png
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt


def main(argv: list[str] | None = None) -> int:
    args = argv if argv is not None else sys.argv[1:]
    ckpt = Path(args[0] if args else "checkpoints/ppo")
    out = Path(args[1] if len(args) > 1 else "docs/ppo_learning_curve.png")
    meta = json.loads((ckpt / "meta.json").read_text())
    curve = meta["curve"]
    xs = [c["timesteps"] for c in curve]
    ys = [c["mean_episode_reward"] for c in curve]
    fig, ax = plt.subplots(figsize=(7, 3.5))
    ax.plot(xs, ys, marker="o")
    ax.set_xlabel("timesteps")
    ax.set_ylabel("mean episode reward (last 50 episodes)")
    ax.set_title(f"attention PPO, seed {meta['seed']}: {meta['timesteps']} steps, {meta['wall_s'] / 60:.0f} min wall")
    ax.grid(alpha=0.3)
    fig.tight_layout()
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=120)
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
