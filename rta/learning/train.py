"""Training the attention PPO with stable-baselines3 on the Table II scenario.

Reward (Table II; where the paper is ambiguous, the choice is written here):

* ``r1 = +2`` once, when the ego first reaches the target lane (centre inside it, heading
  within 0.1 rad);
* ``r2 = -5`` on a collision (the episode then ends, as highway-env does);
* ``lambda1 * |r3| / s`` with ``lambda1 = -0.2``, ``r3 = v - V_target`` (``V_target = 20``
  m/s) and ``s = 20`` m/s by default (``--speed-scale``): the speed error, at most 0.2 per step.
  The shipped policy was trained so. Measured alternatives, each a fine-tune of the shipped
  policy (``docs/training.md``; ``meta.json`` records the reward of every checkpoint):
  ``s = 10`` did not change its speed in 100k steps; ``s = 1`` (Table II's term unnormalised)
  makes every step below 19 m/s negative, and the policy learned to end its episodes by a
  collision (episodes of about 16 steps after 36k steps); ``s = 5`` did not change its speed in
  106k steps (lr 1e-4, then 3e-4);
* ``lambda2 * r4`` with ``lambda2 = 0.2`` and ``r4 = cos(heading)``;
* ``r5 = -2`` for every step in which the footprint crosses an outer road border;
* ``lane_penalty`` (0 by default; the shield-trained policy: -0.3 from 46k steps on) for every
  step whose centre is outside the target lane;
* ``alive_bonus`` (0 by default; ``--alive-bonus``) for every step without a collision. A
  fine-tune with ``s = 4`` and a bonus of 0.5 (no step negative) made the policy hold 20 m/s on
  a free road but not faster in traffic (106k steps; ``docs/training.md``). Trained from
  scratch with ``s = 1`` and a bonus of 1.2 (400k steps) the policy drives near 20 m/s and
  collides in most episodes: shipped as the second policy, ``ppo-fast``.

Training environment: the Table II scenario with the simulation cost cut where that does not
change what the policy learns — 12 other vehicles instead of 24, no collision checks between
other vehicles (the ego's are kept), 100 policy steps per episode, the density drawn from
{1, 1.5, 2} at each reset; optionally (``--start-speed-prob P``) in a share ``P`` of the
episodes the ego's initial speed drawn uniformly from [10, 20] m/s instead of Table II's 20 m/s
(so that the policy sees the slow states the baseline controller may leave it in). Evaluation
uses the real scenario.

Checkpoints are weights only: ``policy.pt`` (the policy's ``state_dict``), ``optimizer.pt``
and ``meta.json`` (timesteps, seed, hyper-parameters, learning curve). Loading uses
``torch.load(..., weights_only=True)``: no pickled code is ever executed.
"""

from __future__ import annotations

import json
import math
import time
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

from rta.constants import LANE_WIDTH_M
from rta.highway.adapter import env_config, prepare_training_episode, world_from_env
from rta.learning.obs import OBS_SHAPE, observe
from rta.world import WorldState

__all__ = ["TableIIRewardWrapper", "make_training_env", "train_ppo", "PPO_KWARGS", "REWARD"]

REWARD = {"r1_target_lane": 2.0, "r2_collision": -5.0, "lambda1_speed_error": -0.2, "lambda2_heading": 0.2,
          "r5_border": -2.0, "v_target_mps": 20.0, "speed_error_scale_mps": 20.0, "alive_bonus": 0.0}

#: Training-environment randomisation (the evaluation scenario is never changed).
TRAINING_ENV = {"start_speed_prob": 0.0, "start_speed_range_mps": (10.0, 20.0)}

#: Fine-tuning from another checkpoint (``init_from``): the critic alone is trained first (its
#: targets changed with the reward; training the shared features on a mis-fitted critic
#: destroyed a trained policy within 20k steps), then everything (at 1e-4 the speed did not
#: move in 56k steps; 3e-4 after the warm-up). ``meta["learning_rates"]`` records each change.
FINE_TUNE = {"critic_warmup_steps": 16_384, "learning_rate": 3e-4}

PPO_KWARGS: dict[str, Any] = {
    "n_steps": 256,
    "batch_size": 128,
    "n_epochs": 5,
    "learning_rate": 3e-4,
    "gamma": 0.95,
    "gae_lambda": 0.95,
    "clip_range": 0.2,
    "ent_coef": 0.0,
}


class TableIIRewardWrapper(gym.Wrapper):
    """The attention-PPO observation (:func:`observe`) and the Table II reward."""

    def __init__(self, env: gym.Env, densities: tuple[float, ...] | None = None, fast: bool = False,
                 start_speed_prob: float = 0.0, start_speed_range_mps: tuple[float, float] = (10.0, 20.0),
                 reward: dict[str, float] | None = None) -> None:
        super().__init__(env)
        self.reward = dict(REWARD if reward is None else reward)
        if not self.reward.get("speed_error_scale_mps", 0.0) > 0.0:
            raise ValueError(
                f"reward: expected speed_error_scale_mps > 0, got {self.reward.get('speed_error_scale_mps')!r}"
            )
        if not 0.0 <= start_speed_prob <= 1.0:
            raise ValueError(f"start_speed_prob: expected a probability in [0, 1], got {start_speed_prob!r}")
        lo, hi = start_speed_range_mps
        if not 0.0 <= lo <= hi:
            raise ValueError(f"start_speed_range_mps: expected 0 <= low <= high, got {start_speed_range_mps!r}")
        self.start_speed_prob = float(start_speed_prob)
        self.start_speed_range_mps = (float(lo), float(hi))
        self.observation_space = gym.spaces.Box(-5.0, 5.0, shape=OBS_SHAPE, dtype=np.float32)
        self.densities = densities
        self.fast = fast
        self._arrived = False
        self._speeds: list[float] = []
        self._interventions: list[float] = []
        self._rng = np.random.default_rng()

    def _world(self) -> WorldState:
        return world_from_env(self.env)

    def reset(self, *, seed: int | None = None, options: dict | None = None) -> tuple[np.ndarray, dict]:
        if seed is not None:
            self._rng = np.random.default_rng(seed)
        if self.densities:
            env_config(self.env)["vehicles_density"] = float(self._rng.choice(self.densities))
        _, info = self.env.reset(seed=seed, options=options)
        speed = None
        if self.start_speed_prob > 0.0 and self._rng.random() < self.start_speed_prob:
            speed = float(self._rng.uniform(*self.start_speed_range_mps))
        prepare_training_episode(self.env, others_collide=not self.fast, ego_speed_mps=speed)
        self._arrived = False
        self._speeds = []
        self._interventions = []
        return observe(self._world(), env_config(self.env).get("target_lane", 1)), info

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict]:
        _, _, terminated, truncated, info = self.env.step(action)
        w = self._world()
        ego = w.ego
        target = env_config(self.env).get("target_lane", 1)
        R = self.reward
        r = 0.0
        if not self._arrived and abs(ego.y_m - LANE_WIDTH_M * target) < LANE_WIDTH_M / 2 and abs(ego.heading_rad) < 0.1:
            self._arrived = True
            r += R["r1_target_lane"]
        if ego.crashed:
            r += R["r2_collision"]
        r += R["lambda1_speed_error"] * abs(ego.speed_mps - R["v_target_mps"]) / R["speed_error_scale_mps"]
        r += R["lambda2_heading"] * math.cos(ego.heading_rad)
        if not ego.crashed:
            r += R.get("alive_bonus", 0.0)
        if abs(ego.y_m - LANE_WIDTH_M * target) >= LANE_WIDTH_M / 2:
            r += R.get("lane_penalty", 0.0)  # every step outside the target lane (0 by default)
        rta = info.get("rta")  # trained through the shield: the monitor's decision of this step
        intervened = rta is not None and rta.get("source") != "ac"
        if intervened:
            r += R.get("intervention_penalty", 0.0)
        self._interventions.append(float(intervened))
        ys = ego.corners()[:, 1]
        lanes = env_config(self.env)["lanes_count"]
        if ys.min() < -LANE_WIDTH_M / 2 or ys.max() > LANE_WIDTH_M * (lanes - 0.5):
            r += R["r5_border"]
        info = dict(info)
        info["reached_target_lane"] = self._arrived
        self._speeds.append(float(ego.speed_mps))
        if terminated or truncated:
            info["episode_stats"] = {"mean_speed_mps": float(np.mean(self._speeds)), "crashed": bool(ego.crashed),
                                     "reached_target_lane": self._arrived,
                                     "intervention_share": float(np.mean(self._interventions))}
        return observe(w, target), float(r), bool(terminated), bool(truncated), info


def make_training_env(seed: int = 0, reward: dict[str, float] | None = None,
                       training_env: dict[str, Any] | None = None) -> gym.Env:
    """The training scenario (module docstring). With ``training_env["shield"]`` (a dict with
    ``horizon_periods``) the agent proposes through a :class:`~rta.highway.SimplexShield` with
    ORCA-Drive as BC — the monitor decides what is applied, the reward's
    ``intervention_penalty`` is charged on every step the AC's proposal was not applied, and the
    other vehicles keep their collision checks (the scenario the monitor's premises describe)."""
    from rta.highway import make_env

    env = make_env(1.5, seed=seed, vehicles_count=12, duration=50)
    te = dict(TRAINING_ENV if training_env is None else training_env)
    shield = te.get("shield")
    if shield:
        from rta.controllers import OrcaDrive
        from rta.highway import SimplexShield

        env = SimplexShield(env, baseline=OrcaDrive(), horizon_periods=int(shield.get("horizon_periods", 1)))
    return TableIIRewardWrapper(env, densities=(1.0, 1.5, 2.0), fast=not shield, reward=reward,
                                start_speed_prob=float(te["start_speed_prob"]),
                                start_speed_range_mps=tuple(te["start_speed_range_mps"]))


def _env_fn(seed: int, reward: dict[str, float] | None = None, training_env: dict[str, Any] | None = None) -> Any:
    def f() -> gym.Env:
        from stable_baselines3.common.monitor import Monitor

        env = Monitor(make_training_env(seed, reward, training_env))
        env.reset(seed=seed)
        return env

    return f


def save_checkpoint(model: Any, out: Path, meta: dict[str, Any]) -> None:
    import torch

    out.mkdir(parents=True, exist_ok=True)
    torch.save(model.policy.state_dict(), out / "policy.pt.tmp")
    torch.save(model.policy.optimizer.state_dict(), out / "optimizer.pt.tmp")
    (out / "policy.pt.tmp").replace(out / "policy.pt")
    (out / "optimizer.pt.tmp").replace(out / "optimizer.pt")
    (out / "meta.json").write_text(json.dumps(meta, indent=1) + "\n")


def build_model(env: Any, seed: int, learning_rate: float | None = None) -> Any:
    import torch
    from stable_baselines3 import PPO

    from rta.learning.network import AttentionPolicy

    torch.set_num_threads(1)
    kw = dict(PPO_KWARGS)
    if learning_rate is not None:
        kw["learning_rate"] = learning_rate
    return PPO(AttentionPolicy, env, seed=seed, device="cpu", verbose=0, **kw)


def checkpoint_progress(remaining: int, start_steps: int, checkpoint_every: int, meta: dict[str, Any], save: Any, *,
                        desc: str, progress: bool = True) -> Any:
    """An SB3 callback: a progress bar, the mean episode reward of the last 50 episodes in
    ``meta["curve"]``, and ``save()`` (a weights-only checkpoint of ``meta``) every
    ``checkpoint_every`` steps and at the end. Shared by every trainer here."""
    from stable_baselines3.common.callbacks import BaseCallback
    from tqdm import tqdm

    t_start = time.perf_counter()
    wall0 = float(meta.get("wall_s", 0.0))

    class Progress(BaseCallback):
        def __init__(self) -> None:
            super().__init__()
            self.bar = tqdm(total=remaining, desc=desc, unit="step", disable=not progress)
            self.last_ckpt = start_steps
            self.rewards: list[float] = []
            self.stats: list[dict] = []

        def _on_step(self) -> bool:
            self.bar.update(self.training_env.num_envs)
            for info in self.locals.get("infos", []):
                ep = info.get("episode")
                if ep is not None:
                    self.rewards.append(float(ep["r"]))
                st = info.get("episode_stats")
                if st is not None:
                    self.stats.append(st)
            if self.num_timesteps - self.last_ckpt >= checkpoint_every:
                self._save()
            return True

        def _save(self) -> None:
            self.last_ckpt = self.num_timesteps
            if self.rewards:
                point = {
                    "timesteps": int(self.num_timesteps),
                    "mean_episode_reward": float(np.mean(self.rewards[-50:])),
                    "episodes": len(self.rewards),
                }
                if self.stats:
                    last = self.stats[-50:]
                    point["mean_speed_mps"] = float(np.mean([st["mean_speed_mps"] for st in last]))
                    point["collision_share"] = float(np.mean([st["crashed"] for st in last]))
                    point["target_lane_share"] = float(np.mean([st["reached_target_lane"] for st in last]))
                    if "intervention_share" in last[-1]:
                        point["intervention_share"] = float(np.mean([st.get("intervention_share", 0.0) for st in last]))
                meta["curve"].append(point)
            meta["timesteps"] = int(self.num_timesteps)
            meta["wall_s"] = wall0 + time.perf_counter() - t_start
            save()

        def _on_training_end(self) -> None:
            self._save()
            self.bar.close()

    return Progress()


def train_ppo(timesteps: int, seed: int, out: str | Path, *, resume: bool = False, n_envs: int = 2,
              checkpoint_every: int = 10_000, progress: bool = True, init_from: str | Path | None = None,
              speed_scale_mps: float | None = None, start_speed_prob: float | None = None,
              alive_bonus: float | None = None, shielded: bool = False,
              intervention_penalty: float | None = None, lane_penalty: float | None = None) -> dict[str, Any]:
    """Train (or resume) the attention PPO; checkpoints every ``checkpoint_every`` steps.

    ``init_from``: a checkpoint folder whose policy weights (not its optimizer state) start a
    new run — fine-tuning under this module's reward; its timesteps are not counted in ``out``.
    ``speed_scale_mps``, ``alive_bonus`` and ``start_speed_prob`` override the reward's ``s``,
    its per-step survival bonus and the share of episodes with a random initial speed (recorded in ``meta.json``; a
    resumed run keeps
    its recorded values). ``shielded``: the agent drives through the Simplex shield (ORCA-Drive
    as BC, k = 1) and ``intervention_penalty`` (default -0.5) is added on every step in which its
    proposal was not applied (:func:`make_training_env`).
    """
    import torch
    from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv

    out_dir = Path(out)
    resuming = resume and (out_dir / "meta.json").exists()
    prior = json.loads((out_dir / "meta.json").read_text()) if resuming else None
    reward = dict(REWARD)
    training_env = dict(TRAINING_ENV)
    if prior is not None:
        reward.update({"speed_error_scale_mps": 20.0, "alive_bonus": 0.0, **prior.get("reward", {})})
        training_env.update({"start_speed_prob": 0.0, **prior.get("training_env", {})})
    else:
        if speed_scale_mps is not None:
            reward["speed_error_scale_mps"] = float(speed_scale_mps)
        if alive_bonus is not None:
            if not (math.isfinite(alive_bonus) and alive_bonus >= 0.0):
                raise ValueError(f"alive_bonus: expected a finite value >= 0, got {alive_bonus!r}")
            reward["alive_bonus"] = float(alive_bonus)
        if start_speed_prob is not None:
            training_env["start_speed_prob"] = float(start_speed_prob)
        if lane_penalty is not None:
            if not (math.isfinite(lane_penalty) and lane_penalty <= 0.0):
                raise ValueError(f"lane_penalty: expected a finite value <= 0, got {lane_penalty!r}")
            reward["lane_penalty"] = float(lane_penalty)
        if shielded:
            training_env["shield"] = {"baseline": "orca-drive", "horizon_periods": 1}
            pen = -0.5 if intervention_penalty is None else float(intervention_penalty)
            if not (math.isfinite(pen) and pen <= 0.0):
                raise ValueError(f"intervention_penalty: expected a finite value <= 0, got {intervention_penalty!r}")
            reward["intervention_penalty"] = pen
    venv = (SubprocVecEnv([_env_fn(seed + i, reward, training_env) for i in range(n_envs)]) if n_envs > 1
            else DummyVecEnv([_env_fn(seed, reward, training_env)]))
    fine_tune = init_from is not None or bool(prior and prior.get("init_from"))
    model = build_model(venv, seed, learning_rate=FINE_TUNE["learning_rate"] if fine_tune else None)
    meta: dict[str, Any] = {
        "seed": seed,
        "timesteps": 0,
        "ppo": PPO_KWARGS,
        "reward": reward,
        "obs_shape": list(OBS_SHAPE),
        "curve": [],
        "wall_s": 0.0,
        "n_envs": n_envs,
        "training_env": training_env,
    }
    if prior is not None:
        meta = prior
        lr_now = FINE_TUNE["learning_rate"] if fine_tune else PPO_KWARGS["learning_rate"]
        hist = meta.setdefault("learning_rates", [])
        if not hist or hist[-1]["learning_rate"] != lr_now:
            hist.append({"from_timesteps": int(meta["timesteps"]), "learning_rate": lr_now})
        model.policy.load_state_dict(torch.load(out_dir / "policy.pt", weights_only=True))
        model.policy.optimizer.load_state_dict(torch.load(out_dir / "optimizer.pt", weights_only=True))
        model.num_timesteps = int(meta["timesteps"])
    elif init_from is not None:
        src = Path(init_from)
        if not (src / "policy.pt").is_file():
            raise FileNotFoundError(f"init_from: expected a checkpoint folder with policy.pt, got {src}")
        model.policy.load_state_dict(torch.load(src / "policy.pt", weights_only=True))
        src_meta = json.loads((src / "meta.json").read_text()) if (src / "meta.json").is_file() else {}
        meta["init_from"] = {"path": str(src), "timesteps": src_meta.get("timesteps"), "reward": src_meta.get("reward"),
                             **FINE_TUNE}

    def phase(until: int, desc: str) -> None:
        start = int(model.num_timesteps)
        if until <= start:
            return
        cb = checkpoint_progress(
            until - start,
            start,
            checkpoint_every,
            meta,
            lambda: save_checkpoint(model, out_dir, meta),
            desc=desc,
            progress=progress,
        )
        model.learn(total_timesteps=until - start, callback=cb, reset_num_timesteps=False)

    if fine_tune and int(model.num_timesteps) < FINE_TUNE["critic_warmup_steps"]:
        critic = {id(p) for m in (model.policy.value_net, model.policy.mlp_extractor.value_net) for p in m.parameters()}
        frozen = [p for p in model.policy.parameters() if id(p) not in critic]
        for p in frozen:
            p.requires_grad_(False)
        phase(min(int(FINE_TUNE["critic_warmup_steps"]), int(timesteps)), "ppo (critic warm-up)")
        for p in frozen:
            p.requires_grad_(True)
    phase(int(timesteps), "ppo")
    venv.close()
    return meta
