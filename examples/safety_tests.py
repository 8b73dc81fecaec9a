"""A user's policy (an SB3-style model with ``predict``) tested behind the Simplex shield.

    python -m pytest examples/safety_tests.py --rta-examples 3 -q
"""

import numpy as np

from rta.highway.adapter import world_from_env
from rta.learning.controller import AttentionPPO
from rta.learning.obs import observe


def test_my_policy_never_collides(simplex_shield, rta_examples):
    ppo = AttentionPPO.load_default()  # stands for "my policy": anything with an action per observation
    for seed in range(rta_examples):
        shield = simplex_shield(density=2.0, seed=seed)
        for _ in range(20):
            world = world_from_env(shield.env)
            action = ppo.normalized_action(world)  # the agent's proposal, in [-1, 1]^2
            _, _, terminated, truncated, info = shield.step(action)
            assert not shield.env.unwrapped.vehicle.crashed, info["rta"]["reason"]
            if terminated or truncated:
                break
        assert np.isfinite(observe(world)).all()
