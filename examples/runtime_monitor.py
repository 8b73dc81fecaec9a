"""An agent driving through the Simplex shield; every switch is printed with its reason.

    python examples/runtime_monitor.py [--density 2] [--seed 0] [--steps 60]
"""

import argparse

from rta import OrcaDrive, make_env
from rta.highway import SimplexShield
from rta.highway.adapter import world_from_env
from rta.learning.controller import AttentionPPO

ap = argparse.ArgumentParser()
ap.add_argument("--density", type=float, default=2.0)
ap.add_argument("--seed", type=int, default=0)
ap.add_argument("--steps", type=int, default=60)
args = ap.parse_args()

agent = AttentionPPO.load_default()  # the shipped attention PPO (weights only)
# k = 1: the proposal is a black box (its bound is the actuator box), so only its first period
# is checked, and the certified backup's recovery after it (docs/evaluation.md)
shield = SimplexShield(make_env(args.density, seed=args.seed), baseline=OrcaDrive(), horizon_periods=1)
shield.reset(seed=args.seed)
mode = None
for t in range(args.steps):
    proposal = agent.normalized_action(world_from_env(shield.env))  # what the agent wants
    _, _, terminated, truncated, info = shield.step(proposal)
    rta = info["rta"]
    if rta["mode"] != mode:
        print(f"t={0.5 * t:5.1f} s  -> {rta['mode']}  ({rta['source']}, {rta['decision_ms']:.1f} ms): {rta['reason']}")
        mode = rta["mode"]
    if terminated or truncated:
        break
print("crashed:", shield.env.unwrapped.vehicle.crashed)
