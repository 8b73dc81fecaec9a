"""The attention network of the paper (Section III-B), as a stable-baselines3 policy.

* ego features and each other vehicle's features through two-layer MLPs of 128 (ReLU),
  separate weights for the ego and the others;
* multi-head attention (4 heads) with the ego's embedding as the query and every present
  vehicle (ego included) as keys and values; absent vehicles are masked out, so a vehicle
  marked absent changes nothing;
* the features ``[ego embedding, attention output]`` (256) feed SB3's actor and critic MLPs of
  256 x 2, and the actor's mean passes through ``tanh`` (throttle, steering in [-1, 1]).
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import torch
from stable_baselines3.common.policies import ActorCriticPolicy
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor
from torch import nn

__all__ = ["AttentionExtractor", "AttentionPolicy"]


class AttentionExtractor(BaseFeaturesExtractor):
    """Observation ``(B, 1 + N, F)`` -> features ``(B, 256)``."""

    def __init__(self, observation_space: gym.spaces.Box, embed_dim: int = 128, heads: int = 4) -> None:
        super().__init__(observation_space, features_dim=2 * embed_dim)
        f = int(observation_space.shape[-1])
        self.ego_mlp = nn.Sequential(nn.Linear(f, embed_dim), nn.ReLU(), nn.Linear(embed_dim, embed_dim), nn.ReLU())
        self.others_mlp = nn.Sequential(nn.Linear(f, embed_dim), nn.ReLU(), nn.Linear(embed_dim, embed_dim), nn.ReLU())
        self.attention = nn.MultiheadAttention(embed_dim, heads, batch_first=True)

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        ego = obs[:, :1, :]
        others = obs[:, 1:, :]
        present = others[:, :, 0] > 0.5  # (B, N)
        e = self.ego_mlp(ego)  # (B, 1, E)
        o = self.others_mlp(others * present.unsqueeze(-1))  # absent rows zeroed
        kv = torch.cat([e, o], dim=1)
        mask = torch.cat([torch.zeros_like(present[:, :1]), ~present], dim=1)  # True = ignore
        att, _ = self.attention(e, kv, kv, key_padding_mask=mask, need_weights=False)
        return torch.cat([e[:, 0], att[:, 0]], dim=-1)


class AttentionPolicy(ActorCriticPolicy):
    """SB3's actor-critic with the attention extractor and a tanh on the action mean."""

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        kwargs.setdefault("features_extractor_class", AttentionExtractor)
        kwargs.setdefault("net_arch", {"pi": [256, 256], "vf": [256, 256]})
        kwargs.setdefault("activation_fn", nn.ReLU)
        super().__init__(*args, **kwargs)

    def _build(self, lr_schedule: Any) -> None:
        super()._build(lr_schedule)
        # the same Linear (its parameters stay in the optimizer), followed by tanh
        self.action_net = nn.Sequential(self.action_net, nn.Tanh())
