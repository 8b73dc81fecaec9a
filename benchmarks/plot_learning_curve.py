"""Plot the PPO learning curve from a checkpoint's meta.json.

    python benchmarks/plot_learning_curve.py checkpoints/ppo docs/ppo_learning_curve.png

A fine-tuned checkpoint (``meta["init_from"]``) is drawn beside the run it started from, one
panel each: the two were trained under different rewards, so their values do not compare.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt


def _panel(ax: plt.Axes, meta: dict, title: str) -> None:
    curve = meta["curve"]
    ax.plot([c["timesteps"] for c in curve], [c["mean_episode_reward"] for c in curve], marker="o", ms=3)
    warm = (meta.get("init_from") or {}).get("critic_warmup_steps")
    if warm:
        ax.axvline(warm, color="grey", ls="--", lw=1)
        ax.text(warm, ax.get_ylim()[0], " critic warm-up ends", fontsize=7, color="grey", va="bottom")
    r = meta.get("reward", {})
    scale = r.get("speed_error_scale_mps", r.get("v_target_mps"))
    ax.set_xlabel("timesteps")
    ax.set_ylabel("mean episode reward (last 50 episodes)")
    ax.set_title(
        f"{title}: {meta['timesteps']} steps, {meta['wall_s'] / 60:.0f} min wall\nspeed term -0.2|v-20|/{scale:g}",
        fontsize=9,
    )
    ax.grid(alpha=0.3)


def main(argv: list[str] | None = None) -> int:
    args = argv if argv is not None else sys.argv[1:]
    ckpt = Path(args[0] if args else "checkpoints/ppo")
    out = Path(args[1] if len(args) > 1 else "docs/ppo_learning_curve.png")
    meta = json.loads((ckpt / "meta.json").read_text())
    src = meta.get("init_from")
    src_meta = None
    if src and (Path(src["path"]) / "meta.json").exists():
        src_meta = json.loads((Path(src["path"]) / "meta.json").read_text())
    n = 2 if src_meta else 1
    fig, axes = plt.subplots(1, n, figsize=(6.5 * n, 3.6), squeeze=False)
    if src_meta:
        _panel(axes[0, 0], src_meta, f"attention PPO, seed {src_meta['seed']}")
        _panel(axes[0, 1], meta, f"fine-tuned from it, seed {meta['seed']}")
    else:
        _panel(axes[0, 0], meta, f"attention PPO, seed {meta['seed']}")
    fig.tight_layout()
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=120)
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
