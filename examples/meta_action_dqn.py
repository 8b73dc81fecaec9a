"""An SB3 DQN choosing highway-env's meta-actions, trained and driven through the shield.

    python examples/meta_action_dqn.py [OUT_DIR] [--steps 3000] [--episodes 3] [--density 1.5]

highway-env's own examples train DQN on ``DiscreteMetaAction`` (``LANE_LEFT``, ``IDLE``,
``LANE_RIGHT``, ``FASTER``, ``SLOWER``). Here the agent does the same on the Table II scenario
through ``SimplexShield(env, OrcaDrive(), action="meta")``: the shield's ``action_space`` is
``Discrete(5)``, each meta-action becomes the continuous command highway-env's ``MDPVehicle``
would apply for it (``rta.highway.meta_action``), and the monitor certifies that command like
any agent's proposal — so the DQN learns, and is evaluated, with the shield in the loop.

1. **Training**: ``DQN("MlpPolicy")`` on the env's Kinematics observation (5 vehicles × 5
   features) for ``--steps`` steps (3,000 by default: about 10 minutes on one core, the shield
   deciding each step; ``--steps 200`` about 40 s). The speed grid of FASTER / SLOWER is 10, 15,
   20 m/s (Table II's ego is limited to 20 m/s; highway-env's default grid, 20-30 m/s, would
   leave SLOWER nothing below 20).
2. **Saved weights only**: ``OUT_DIR/policy.pt`` (the policy's ``state_dict``, ``torch.save``)
   and ``OUT_DIR/meta.json``; the project loads models with ``torch.load(..., weights_only=True)``,
   and ``model.save`` would pickle code, so it is not used. The evaluation loads the file back.
3. **Evaluation**: ``--episodes`` seeded episodes through the shield (collisions, mean speed, AC
   share: the share of decisions where the DQN's meta-action drove), and the same policy
   unshielded (its meta-actions' commands applied directly) beside it.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

TARGET_SPEEDS = (10.0, 15.0, 20.0)
NET_ARCH = [256, 256]


def shielded_env(density: float, seed: int):
    from rta.controllers import OrcaDrive
    from rta.highway import SimplexShield, make_env

    return SimplexShield(make_env(density, seed=seed), OrcaDrive(), action="meta", target_speeds=TARGET_SPEEDS)


def new_model(env, steps: int, seed: int):
    from stable_baselines3 import DQN

    return DQN("MlpPolicy", env, policy_kwargs={"net_arch": NET_ARCH}, learning_rate=5e-4, buffer_size=15000,
               learning_starts=min(200, max(steps // 4, 1)), batch_size=32, gamma=0.8, train_freq=1,
               gradient_steps=1, target_update_interval=50, exploration_fraction=0.7, seed=seed, device="cpu",
               verbose=0)


def evaluate(model, density: float, episodes: int, steps: int, shielded: bool) -> dict:
    """Seeded episodes (seeds 100, 101, ...): collisions, mean speed, AC share (shielded)."""
    from rta.controllers import ActuatorLimits
    from rta.highway import MetaActionController, make_env

    collisions, speeds, ac, decisions = 0, [], 0, 0
    for ep in range(episodes):
        seed = 100 + ep
        if shielded:
            env = shielded_env(density, seed)
            obs, _ = env.reset(seed=seed)
        else:
            env = make_env(density, seed=seed)
            obs, _ = env.reset(seed=seed)
            lim = ActuatorLimits()
            conv = MetaActionController(lim, TARGET_SPEEDS)
        for _ in range(steps):
            action, _ = model.predict(obs, deterministic=True)
            if shielded:
                obs, _, terminated, truncated, info = env.step(action)
                ac += info["rta"]["source"] == "ac"
                collisions += "collision" in info["rta"]
            else:
                base = env.unwrapped
                command = conv.command(base.vehicle, base.road.network, int(action))
                obs, _, terminated, truncated, info = env.step(lim.to_action(*command))
                collisions += bool(base.vehicle.crashed)
            decisions += 1
            speeds.append(float(env.unwrapped.vehicle.speed))
            if terminated or truncated:
                break
        env.close()
    out = {"episodes": episodes, "decisions": decisions, "collisions": collisions,
           "mean_speed_mps": float(np.mean(speeds)) if speeds else 0.0}
    if shielded:
        out["ac_share"] = ac / max(decisions, 1)
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("out", nargs="?", default="out/meta_action_dqn")
    ap.add_argument("--steps", type=int, default=3000, help="training steps through the shield")
    ap.add_argument("--episodes", type=int, default=3, help="evaluation episodes")
    ap.add_argument("--eval-steps", type=int, default=60, help="decisions per evaluation episode at most")
    ap.add_argument("--density", type=float, default=1.5)
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()
    import torch

    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    env = shielded_env(args.density, args.seed)
    env.reset(seed=args.seed)
    model = new_model(env, args.steps, args.seed)
    t0 = time.perf_counter()
    model.learn(total_timesteps=args.steps)
    wall = time.perf_counter() - t0
    print(f"trained {args.steps} steps through the shield in {wall:.0f} s")
    torch.save(model.policy.state_dict(), out / "policy.pt")  # weights only, no pickled code
    (out / "meta.json").write_text(json.dumps({"steps": args.steps, "seed": args.seed, "density": args.density,
                                               "net_arch": NET_ARCH, "target_speeds": TARGET_SPEEDS,
                                               "wall_s": wall}, indent=2))
    env.close()

    # load it back as weights only, into a fresh model of the same architecture
    env = shielded_env(args.density, args.seed)
    loaded = new_model(env, args.steps, args.seed)
    loaded.policy.load_state_dict(torch.load(out / "policy.pt", weights_only=True))
    env.close()
    for shielded in (True, False):
        r = evaluate(loaded, args.density, args.episodes, args.eval_steps, shielded)
        what = "shielded  " if shielded else "unshielded"
        share = f", AC share {r['ac_share']:.0%}" if shielded else ""
        print(f"{what}: {r['episodes']} episodes, {r['decisions']} decisions, {r['collisions']} collisions, "
              f"mean speed {r['mean_speed_mps']:.1f} m/s{share}")
    print(f"weights: {out / 'policy.pt'}")


if __name__ == "__main__":
    main()
