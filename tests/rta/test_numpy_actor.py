"""The attention PPO's actor in numpy (``rta.learning.numpy_actor``), the one the monitor runs:
within 1e-6 of the torch forward (SB3's whole deterministic forward) on every shipped
checkpoint, on random observations and on the observations of real episodes; the decisions
of an episode through the monitor the same whichever forward runs."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from rta.learning.controller import AttentionPPO
from rta.learning.numpy_actor import NumpyActor
from rta.learning.obs import OBS_SHAPE, observe

TOL = 1e-6
LOADERS = ["load_shield", "load_default", "load_fast"]


def _sb3(ctrl: AttentionPPO, obs: np.ndarray) -> np.ndarray:
    with torch.no_grad():
        full, _, _ = ctrl.policy(torch.as_tensor(obs[None]), deterministic=True)
    return np.asarray(full[0].numpy(), dtype=np.float64)


def _random_obs(rng: np.random.Generator) -> np.ndarray:
    obs = rng.uniform(-2.0, 2.0, OBS_SHAPE).astype(np.float32)
    n = int(rng.integers(0, OBS_SHAPE[0]))
    obs[:, 0] = 0.0
    obs[0, 0] = obs[1:1 + n, 0] = 1.0
    if rng.random() < 0.5:
        obs[1 + n:] = 0.0  # absent rows as observe writes them (else garbage: masked out)
    return obs


def _episode_observations(ctrl: AttentionPPO, want: int, steps: int = 30) -> list[np.ndarray]:
    """The observations of episodes the controller drives alone (seeds 0, 1, ... until ``want``:
    the speed-trained policy collides early)."""
    from rta import closed_loop
    from rta.controllers import ActuatorLimits
    from rta.highway import make_env

    out: list[np.ndarray] = []
    seed = 0
    while len(out) < want and seed < 20:
        env = make_env(1.5, seed=seed)
        out += [observe(st.world, ctrl.target_lane)
                for st in closed_loop.run(env, closed_loop.policy(ctrl), steps, limits=ActuatorLimits())]
        seed += 1
    return out


@pytest.fixture(scope="module", params=LOADERS)
def ctrl(request) -> AttentionPPO:
    return getattr(AttentionPPO, request.param)()


def test_random_observations_within_1e6(ctrl: AttentionPPO) -> None:
    actor = NumpyActor.from_policy(ctrl.policy)
    rng = np.random.default_rng(7)
    d = max(np.abs(actor(o) - _sb3(ctrl, o)).max() for o in (_random_obs(rng) for _ in range(300)))
    assert d <= TOL, d


def test_real_observations_within_1e6(ctrl: AttentionPPO) -> None:
    observations = _episode_observations(ctrl, want=30)
    assert len(observations) >= 30
    d = max(np.abs(ctrl._actor(o) - _sb3(ctrl, o)).max() for o in observations)
    assert d <= TOL, d


def test_normalized_action_is_the_numpy_actor_and_follows_the_weights() -> None:
    ctrl = AttentionPPO.load_shield()
    from rta.highway import make_env
    from rta.highway.adapter import world_from_env

    w = world_from_env(make_env(1.5, seed=3))
    a = ctrl.normalized_action(w)
    assert np.array_equal(a, ctrl._actor(observe(w, ctrl.target_lane)))
    assert np.abs(a - ctrl.normalized_action_torch(w)).max() <= TOL
    # a weight changed in place (a training step, load_state_dict) is read again
    with torch.no_grad():
        ctrl.policy.action_net[0].bias += 0.25
    b = ctrl.normalized_action(w)
    assert not np.allclose(a, b) and np.abs(b - ctrl.normalized_action_torch(w)).max() <= TOL
    # a built policy (not loaded) gets its actor when first used
    torch.manual_seed(0)
    fresh = AttentionPPO(AttentionPPO.build_policy())
    assert np.abs(fresh.normalized_action(w) - fresh.normalized_action_torch(w)).max() <= TOL


def test_the_monitors_decisions_are_the_same_with_either_forward(monkeypatch) -> None:
    """An episode through the shield-trained PPO's monitor, the actor in numpy and in torch:
    the same decisions (each command's source and the commands within the actor's 1e-6,
    scaled by the actuator range)."""
    from rta import closed_loop
    from rta.controllers import ActuatorLimits
    from rta.evaluation import make_controller
    from rta.highway import make_env

    def run() -> list:
        ctrl = make_controller("simplex/ppo-shield", 1, "switch")
        ctrl.reset()
        return list(closed_loop.run(make_env(1.5, seed=0), closed_loop.policy(ctrl), 25, limits=ActuatorLimits()))

    fast = run()
    monkeypatch.setattr(AttentionPPO, "normalized_action", AttentionPPO.normalized_action_torch)
    slow = run()
    assert len(fast) == len(slow) >= 10
    for a, b in zip(fast, slow, strict=True):
        assert getattr(a.decision, "source", None) == getattr(b.decision, "source", None)
        assert np.allclose(a.command, b.command, rtol=0, atol=10 * TOL)
