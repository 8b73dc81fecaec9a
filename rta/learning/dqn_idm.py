"""The "DQN & IDM" baseline of Table I: a DQN picks the lane, IDM drives in it.

High level (2 Hz, the policy period): a stable-baselines3 DQN over three decisions — keep the
lane, change one lane left, change one lane right — from the attention PPO's observation
(:func:`rta.learning.obs.observe`, flattened). Low level (:class:`IdmLane`): the acceleration
of highway-env's IDM (its parameters: a = 3 m/s², b = 5 m/s², s0 = 10 m between centres,
T = 1.5 s, delta = 4, desired speed V_target = 20 m/s) against the leader in the current and in
the chosen lane (the smaller), and a steering law that turns the heading toward the chosen
lane's centre; the command is held for the policy period, which is the lag between the two
levels that the paper names.

Trained on the Table II reward (:class:`rta.learning.train.TableIIRewardWrapper`) in the same
cheaper training environment as the PPO; checkpoints are weights only (the Q-network's
``state_dict``), loaded with ``torch.load(weights_only=True)``.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

from reach import Interval
from rta.constants import LANE_WIDTH_M, LANES
from rta.controllers.base import ActuatorLimits
from rta.highway.adapter import world_from_env
from rta.learning.obs import OBS_SHAPE, observe
from rta.world import VehicleState, WorldSet, WorldState

__all__ = ["IdmLane", "DqnIdm", "train_dqn_idm", "DQN_KWARGS", "DEFAULT_DQN_WEIGHTS"]

DEFAULT_DQN_WEIGHTS = Path(__file__).resolve().parent.parent / "data" / "dqn_idm.pt"
LANE_CHANGES = (0, -1, +1)  # keep, left (lane index - 1), right (lane index + 1)

DQN_KWARGS: dict[str, Any] = {
    "learning_rate": 5e-4,
    "buffer_size": 15_000,
    "learning_starts": 200,
    "batch_size": 32,
    "gamma": 0.9,
    "train_freq": 1,
    "gradient_steps": 1,
    "target_update_interval": 50,
    "exploration_fraction": 0.3,
    "exploration_final_eps": 0.05,
    "policy_kwargs": {"net_arch": [256, 256]},
}


class IdmLane:
    """IDM acceleration and lane-centre steering toward ``target_lane`` (see the module doc)."""

    accel_max_mps2: float = 3.0  # IDM's a
    comfort_decel_mps2: float = 5.0  # IDM's b
    jam_distance_m: float = 10.0  # IDM's s0, between centres
    time_headway_s: float = 1.5  # IDM's T
    accel_exponent: float = 4.0  # IDM's delta

    def __init__(
        self,
        v_target_mps: float = 20.0,
        lanes: int = LANES,
        lane_width_m: float = LANE_WIDTH_M,
        lr_m: float = 2.5,
        limits: ActuatorLimits | None = None,
    ) -> None:
        self.v_target_mps = float(v_target_mps)
        self.lanes = lanes
        self.lane_width_m = lane_width_m
        self.lr_m = lr_m
        self.limits = limits or ActuatorLimits()

    def _leader(self, world: WorldState, lane: int) -> VehicleState | None:
        ego = world.ego
        y = lane * self.lane_width_m
        ahead = [o for o in world.others if abs(o.y_m - y) < self.lane_width_m / 2 and o.x_m > ego.x_m]
        return min(ahead, key=lambda o: o.x_m) if ahead else None

    def _idm(self, ego: VehicleState, leader: VehicleState | None) -> float:
        v = max(ego.speed_mps, 0.0)
        free = self.accel_max_mps2 * (1.0 - (v / self.v_target_mps) ** self.accel_exponent)
        if leader is None:
            return free
        d = max(leader.x_m - ego.x_m, 1e-3)  # centre to centre, as highway-env's IDM
        dv = v - leader.speed_mps
        s_star = (
            self.jam_distance_m
            + v * self.time_headway_s
            + v * dv / (2.0 * math.sqrt(self.accel_max_mps2 * self.comfort_decel_mps2))
        )
        return free - self.accel_max_mps2 * (max(s_star, 0.0) / d) ** 2

    def command(self, world: WorldState, target_lane: int) -> tuple[float, float]:
        ego = world.ego
        lane = int(np.clip(round(ego.y_m / self.lane_width_m), 0, self.lanes - 1))
        tl = int(np.clip(target_lane, 0, self.lanes - 1))
        acc = min(self._idm(ego, self._leader(world, lane)), self._idm(ego, self._leader(world, tl)))
        # lateral: heading toward the lane centre (highway-env's steering_control gains)
        lat_err = tl * self.lane_width_m - ego.y_m
        v = max(ego.speed_mps, 1.0)
        heading_ref = math.asin(float(np.clip(0.6 * lat_err / v, -1.0, 1.0)))
        heading_ref = float(np.clip(heading_ref, -math.pi / 4, math.pi / 4))
        yaw_rate = 1.0 * (heading_ref - ego.heading_rad)
        sin_beta = float(np.clip(self.lr_m * yaw_rate / v, -0.99, 0.99))
        steer = math.atan(2.0 * math.tan(math.asin(sin_beta)))
        lim = self.limits
        return (float(np.clip(acc, lim.accel_min_mps2, lim.accel_max_mps2)),
                float(np.clip(steer, -lim.steering_max_rad, lim.steering_max_rad)))


class DiscreteLaneWrapper(gym.Wrapper):
    """Training env: the DQN's lane decision, executed by :class:`IdmLane` (flattened obs)."""

    def __init__(self, env: gym.Env) -> None:
        super().__init__(env)
        self.action_space = gym.spaces.Discrete(len(LANE_CHANGES))
        n = int(np.prod(OBS_SHAPE))
        self.observation_space = gym.spaces.Box(-5.0, 5.0, shape=(n,), dtype=np.float32)
        self.low = IdmLane()
        self.limits = ActuatorLimits()

    def reset(self, **kw: Any) -> tuple[np.ndarray, dict]:
        obs, info = self.env.reset(**kw)
        return np.asarray(obs, dtype=np.float32).reshape(-1), info

    def step(self, action: Any) -> tuple[np.ndarray, float, bool, bool, dict]:
        world = world_from_env(self.env)
        lane = int(np.clip(round(world.ego.y_m / LANE_WIDTH_M), 0, LANES - 1))
        cmd = self.low.command(world, lane + LANE_CHANGES[int(action)])
        obs, r, term, trunc, info = self.env.step(self.limits.to_action(*cmd))
        return np.asarray(obs, dtype=np.float32).reshape(-1), float(r), bool(term), bool(trunc), dict(info)


class DqnIdm:
    """The trained DQN & IDM baseline as a controller (``command(world)``)."""

    name = "dqn-idm"

    def __init__(self, q_net: Any, target_lane: int = 1) -> None:
        self.q_net = q_net
        self.target_lane = target_lane
        self.low = IdmLane()

    @staticmethod
    def build_policy() -> Any:
        import torch
        from stable_baselines3.dqn.policies import DQNPolicy

        obs_space = gym.spaces.Box(-5.0, 5.0, shape=(int(np.prod(OBS_SHAPE)),), dtype=np.float32)
        policy = DQNPolicy(obs_space, gym.spaces.Discrete(len(LANE_CHANGES)), lambda _: 5e-4, net_arch=[256, 256])
        policy.set_training_mode(False)
        torch.set_num_threads(1)
        return policy

    @classmethod
    def load(cls, path: str | Path) -> DqnIdm:
        from rta.learning.weights import load_state_dict

        state, _ = load_state_dict(path, "DqnIdm.load")
        policy = cls.build_policy()
        policy.load_state_dict(state)
        return cls(policy)

    @classmethod
    def load_default(cls) -> DqnIdm:
        return cls.load(DEFAULT_DQN_WEIGHTS)

    def decision(self, world: WorldState) -> int:
        import torch

        obs = torch.as_tensor(observe(world, self.target_lane).reshape(1, -1))
        with torch.no_grad():
            q = self.q_net.q_net(obs)
        return int(torch.argmax(q, dim=1)[0])

    def command(self, world: WorldState) -> tuple[float, float]:
        lane = int(np.clip(round(world.ego.y_m / LANE_WIDTH_M), 0, LANES - 1))
        return self.low.command(world, lane + LANE_CHANGES[self.decision(world)])

    def command_set(self, world_set: WorldSet) -> Interval:
        """A black box: the actuator box."""
        return ActuatorLimits().box()


def train_dqn_idm(timesteps: int, seed: int, out: str | Path, *, resume: bool = False, checkpoint_every: int = 5_000,
                  progress: bool = True) -> dict[str, Any]:
    """Train (or resume the weights of) the DQN; weights-only checkpoints every
    ``checkpoint_every`` steps. A resumed run restores the Q-network (not the replay buffer)."""
    import torch
    from stable_baselines3 import DQN
    from stable_baselines3.common.monitor import Monitor

    from rta.learning.train import checkpoint_progress, make_training_env

    torch.set_num_threads(1)
    out_dir = Path(out)
    env = Monitor(DiscreteLaneWrapper(make_training_env(seed)))
    env.reset(seed=seed)
    model = DQN("MlpPolicy", env, seed=seed, device="cpu", verbose=0, **DQN_KWARGS)
    meta: dict[str, Any] = {"seed": seed, "timesteps": 0, "dqn": DQN_KWARGS, "curve": [], "wall_s": 0.0}
    if resume and (out_dir / "meta.json").exists():
        meta = json.loads((out_dir / "meta.json").read_text())
        model.policy.load_state_dict(torch.load(out_dir / "policy.pt", weights_only=True))
        model.num_timesteps = int(meta["timesteps"])
        model.learning_starts = model.num_timesteps + int(DQN_KWARGS["learning_starts"])
    start = int(meta["timesteps"])
    remaining = max(int(timesteps) - start, 0)

    def save() -> None:
        out_dir.mkdir(parents=True, exist_ok=True)
        torch.save(model.policy.state_dict(), out_dir / "policy.pt.tmp")
        (out_dir / "policy.pt.tmp").replace(out_dir / "policy.pt")
        (out_dir / "meta.json").write_text(json.dumps(meta, indent=1) + "\n")

    cb = checkpoint_progress(remaining, start, checkpoint_every, meta, save, desc="dqn-idm", progress=progress)
    if remaining > 0:
        model.learn(total_timesteps=remaining, callback=cb, reset_num_timesteps=False)
    env.close()
    return meta
