"""The attention PPO's actor in numpy (``rta.learning.numpy_actor``), the one the monitor runs:
within 1e-6 of the torch forward (SB3's whole deterministic forward) on every shipped
checkpoint, on random observations and on the observations of real episodes; the decisions
of an episode through the monitor the same whichever forward runs; and the same floats as the
numpy actor as it was (``_reference``: its forward before its layers were read once)."""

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


def _reference(actor: NumpyActor, obs: np.ndarray, features: bool = False) -> np.ndarray:
    """The numpy actor's forward as it was (rta/learning/numpy_actor.py at 1dadf9d), on its
    weights: the action, or the features ``[ego embedding, attention output]``."""
    w = actor._w

    def mlp(name: str, x: np.ndarray) -> np.ndarray:
        n = 0
        while f"{name}{n}.WT" in w:
            x = np.maximum(x @ w[f"{name}{n}.WT"] + w[f"{name}{n}.b"], 0.0)
            n += 1
        return x

    obs = np.asarray(obs, dtype=np.float32).astype(np.float64)
    e = mlp("ego", obs[:1])
    others = obs[1:]
    o = mlp("oth", others[others[:, 0] > 0.5])
    kv = np.concatenate([e, o], axis=0)
    E, H, D = actor.embed, actor.heads, actor.head_dim
    win, bin_ = w["in.WT"], w["in.b"]
    q = e[0] @ win[:, :E] + bin_[:E]
    kvp = kv @ win[:, E:] + bin_[E:]
    qh, kh, vh = q.reshape(H, D), kvp[:, :E].reshape(-1, H, D), kvp[:, E:].reshape(-1, H, D)
    s = np.einsum("hd,nhd->hn", qh, kh) * actor.scale
    s = np.exp(s - s.max(axis=1, keepdims=True))
    a = s / s.sum(axis=1, keepdims=True)
    att = np.einsum("hn,nhd->hd", a, vh).reshape(E)
    feats = np.concatenate([e[0], att @ w["out.WT"] + w["out.b"]])
    if features:
        return feats
    h = mlp("pi", feats[None])
    return np.tanh(h[0] @ w["act.WT"] + w["act.b"]).astype(np.float32).astype(np.float64)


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
    # the same floats as the actor as it was, to the bit
    assert all(np.array_equal(ctrl._actor(o), _reference(ctrl._actor, o)) for o in observations)


def test_the_same_floats_as_the_actor_as_it_was(ctrl: AttentionPPO) -> None:
    """Every action the bit of the forward as it was, on random observations (every count of
    present vehicles, absent rows zero or garbage), and the features before the action layer's
    rounding too."""
    actor = ctrl._actor
    rng = np.random.default_rng(11)
    for _ in range(300):
        o = _random_obs(rng)
        assert np.array_equal(actor(o), _reference(actor, o))
        assert np.array_equal(actor.features(o), _reference(actor, o, features=True))
        assert np.array_equal(actor._mlp("pi", actor.features(o)[None]),
                              _reference_pi(actor, _reference(actor, o, features=True)))


def _reference_pi(actor: NumpyActor, feats: np.ndarray) -> np.ndarray:
    w = actor._w
    x = feats[None]
    for n in range(2):
        x = np.maximum(x @ w[f"pi{n}.WT"] + w[f"pi{n}.b"], 0.0)
    return x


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
