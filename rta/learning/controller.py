"""The attention PPO as a controller: ``command(world) -> (accel_mps2, steering_rad)``."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from reach import Interval
from reach.errors import InvalidInputError
from rta.controllers.base import ActuatorLimits
from rta.learning.obs import OBS_SHAPE, observe
from rta.world import WorldSet, WorldState

__all__ = ["AttentionPPO", "DEFAULT_WEIGHTS", "FAST_WEIGHTS", "SHIELD_WEIGHTS"]

DEFAULT_WEIGHTS = Path(__file__).resolve().parent.parent / "data" / "attention_ppo.pt"
#: A second shipped policy, trained from scratch for speed (docs/training.md): it drives near
#: 20 m/s and collides in most episodes — the reckless AC of the paper's Table I, for Simplex.
FAST_WEIGHTS = Path(__file__).resolve().parent.parent / "data" / "attention_ppo_fast.pt"
#: A third policy: the speed-trained one fine-tuned *through the shield* (``train ppo --shielded``:
#: ORCA-Drive as BC, a penalty on every intervention), named ``ppo-shield``.
SHIELD_WEIGHTS = Path(__file__).resolve().parent.parent / "data" / "attention_ppo_shield.pt"


class AttentionPPO:
    """The paper's attention PPO (deterministic: the tanh of the policy mean).

    Load with :meth:`load` (a weights-only ``state_dict`` file) or :meth:`load_default` (the
    shipped weights). ``command_set`` propagates the world set through the observation map
    and the network (:mod:`rta.learning.bounds`): ``bound="ibp"`` (default, fast, loose),
    ``"deepz"`` or ``"both"`` (tighter, slower), ``"deept"`` (affine forms through attention
    and softmax too: the tightest).
    """

    name = "ppo"

    def __init__(
        self, policy: Any, target_lane: int = 1, limits: ActuatorLimits | None = None, bound: str = "ibp"
    ) -> None:
        if bound not in ("ibp", "deepz", "both", "deept"):
            raise InvalidInputError(f"AttentionPPO: expected bound 'ibp', 'deepz', 'both' or 'deept', got {bound!r}")
        self.policy = policy
        self.target_lane = target_lane
        self.limits = limits or ActuatorLimits()
        self.bound = bound
        self.weights_path: Path | None = None
        self._actor: Any = None  # the numpy actor (rta.learning.numpy_actor), read from the policy when first used

    @classmethod
    def build_policy(cls) -> Any:
        import gymnasium as gym
        import torch

        from rta.learning.network import AttentionPolicy

        obs_space = gym.spaces.Box(-5.0, 5.0, shape=OBS_SHAPE, dtype=np.float32)
        act_space = gym.spaces.Box(-1.0, 1.0, shape=(2,), dtype=np.float32)
        policy = AttentionPolicy(obs_space, act_space, lambda _: 3e-4)
        policy.set_training_mode(False)
        torch.set_num_threads(1)
        return policy

    @classmethod
    def load(cls, path: str | Path, **kw: Any) -> AttentionPPO:
        """From a weights-only ``state_dict`` (``policy.pt`` of a training checkpoint)."""
        from rta.learning.weights import load_state_dict

        state, p = load_state_dict(path, "AttentionPPO.load")
        policy = cls.build_policy()
        policy.load_state_dict(state)
        ctrl = cls(policy, **kw)
        ctrl.weights_path = p
        from rta.learning.numpy_actor import NumpyActor

        ctrl._actor = NumpyActor.from_policy(policy)  # the weights read once, at load
        return ctrl

    @classmethod
    def load_default(cls) -> AttentionPPO:
        """The weights shipped in the package (``rta/data/attention_ppo.pt``)."""
        return cls.load(DEFAULT_WEIGHTS)

    @classmethod
    def load_fast(cls) -> AttentionPPO:
        """The speed-trained policy shipped beside the default (``rta/data/attention_ppo_fast.pt``),
        named ``ppo-fast``."""
        ctrl = cls.load(FAST_WEIGHTS)
        ctrl.name = "ppo-fast"
        return ctrl

    @classmethod
    def load_shield(cls) -> AttentionPPO:
        """The policy trained through the shield (``rta/data/attention_ppo_shield.pt``), named
        ``ppo-shield``."""
        ctrl = cls.load(SHIELD_WEIGHTS)
        ctrl.name = "ppo-shield"
        return ctrl

    def normalized_action(self, world: WorldState) -> np.ndarray:
        """The deterministic action (the tanh of the actor's mean) in [-1, 1]: the actor in
        numpy (:class:`~rta.learning.numpy_actor.NumpyActor`, its weights read from
        ``self.policy`` once, again when they change in place), within 1e-6 of the torch
        forward (:meth:`normalized_action_torch`)."""
        actor = self._actor
        if actor is None or actor.stale():
            from rta.learning.numpy_actor import NumpyActor

            actor = self._actor = NumpyActor.from_policy(self.policy)
        return actor(observe(world, self.target_lane))

    def normalized_action_torch(self, world: WorldState) -> np.ndarray:
        """:meth:`normalized_action` through the torch module (training's forward)."""
        import torch

        obs = torch.as_tensor(observe(world, self.target_lane)[None])
        pol = self.policy
        with torch.no_grad():
            # the deterministic action is the actor's mean: SB3's forward without the critic and
            # the distribution object (the same operations, so the same floats)
            feats = pol.extract_features(obs, pol.pi_features_extractor)
            action = pol.action_net(pol.mlp_extractor.forward_actor(feats))
        return np.asarray(action[0].numpy(), dtype=np.float64)

    def command(self, world: WorldState) -> tuple[float, float]:
        return self.limits.from_action(self.normalized_action(world))

    def command_set(self, world_set: WorldSet) -> Interval:
        """A sound box over (accel_mps2, steering_rad) containing ``command(w)`` for every
        world state ``w`` of ``world_set`` (interval bound propagation; see ``bounds``)."""
        from rta.learning.bounds import command_bounds

        return command_bounds(self, world_set, self.bound)
