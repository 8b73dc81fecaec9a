"""rta.highway.make and rta.highway.support: every listed environment builds, resets and steps
with continuous and with meta-actions; the reward workaround keeps highway-env's terms; bad
names and kinds are refused by name; support says what the shield models."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

import rta.highway as rh
from reach.errors import InvalidInputError, UnknownOptionError

pytest.importorskip("highway_env")
from rta.highway.factory import ACTION_TERMS, ENV_IDS  # noqa: E402

V0 = ("highway-v0", "exit-v0", "merge-v0", "roundabout-v0", "racetrack-v0", "intersection-v0", "u-turn-v0")
STEPS = 5


def _make(name: str, action: str, **kw):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # highway-env's "-v0 is out of date" notice
        return rh.make(name, action=action, seed=0, **kw)


def _actions(env, kind: str) -> list:
    if kind == "continuous":
        return [np.array([0.2 * np.sin(k), 0.05 * np.cos(k)], dtype=np.float32) for k in range(STEPS)]
    at = env.unwrapped.action_type
    names = ["LANE_LEFT", "IDLE", "FASTER", "LANE_RIGHT", "SLOWER"]
    return [at.actions_indexes.get(names[k], at.actions_indexes["IDLE"]) for k in range(STEPS)]


def _own_rewards(env, action) -> tuple[dict, dict]:
    """Ours (the subclass's) and highway-env's own class's terms at the same state; highway-env's
    called with a meta-action index (its terms that read the action would raise on an array)."""
    base = env.unwrapped
    own_cls = type(base).__mro__[1]
    return base._rewards(action), own_cls._rewards(base, 1)


@pytest.mark.parametrize("kind", ["continuous", "meta"])
@pytest.mark.parametrize("name", V0)
def test_every_env_builds_resets_and_steps(name: str, kind: str) -> None:
    from highway_env.envs.common.action import ContinuousAction, DiscreteMetaAction

    env = _make(name, kind)
    base = env.unwrapped
    own_cls = type(base).__mro__[1]
    assert type(base).__name__ == own_cls.__name__ and own_cls.__module__.startswith("highway_env.envs")
    if kind == "continuous":
        assert type(base.action_type) is ContinuousAction
        rh.check_continuous_action(env)  # what SimplexShield reads
    else:
        assert isinstance(base.action_type, DiscreteMetaAction)
    for a in _actions(env, kind):
        obs, reward, terminated, truncated, info = env.step(a)
        assert np.isfinite(float(reward))
        assert obs is not None
        ours, theirs = _own_rewards(env, a)
        assert set(ours) == set(theirs) and info["rewards"].keys() == ours.keys()
        for term in ours:
            if term not in ACTION_TERMS:  # the terms that do not depend on the action's kind
                assert float(ours[term]) == pytest.approx(float(theirs[term]), abs=1e-12), (name, term)
        if kind == "meta" and "action_reward" not in ours:  # all of highway-env's own reward
            assert float(reward) == pytest.approx(float(own_cls._reward(base, a)), abs=1e-12)
        if terminated or truncated:
            env.reset(seed=1)
    env.close()


@pytest.mark.parametrize("name", [n for n in ENV_IDS if n not in V0])
def test_the_v1_ids_build(name: str) -> None:
    env = _make(name, "continuous")
    env.step(np.zeros(2, dtype=np.float32))
    env.close()


@pytest.mark.parametrize("name", ["merge-v0", "roundabout-v0"])
def test_the_lane_change_term_for_either_kind(name: str) -> None:
    """highway-env's own lane_change_reward raises on a continuous action; ours is 0 for it and
    highway-env's value for meta-actions."""
    env = _make(name, "continuous")
    base = env.unwrapped
    a = np.array([0.1, 0.0], dtype=np.float32)
    with pytest.raises(ValueError):
        type(base).__mro__[1]._rewards(base, a)
    assert base._rewards(a)["lane_change_reward"] is False
    env = _make(name, "meta")
    base = env.unwrapped
    for idx, act in base.action_type.actions.items():
        assert base._rewards(idx)["lane_change_reward"] == (idx in [0, 2]) == (act in ("LANE_LEFT", "LANE_RIGHT"))


def test_the_action_term_on_racetrack() -> None:
    env = _make("racetrack-v0", "continuous")
    a = np.array([0.3, -0.4], dtype=np.float32)
    assert env.unwrapped._rewards(a)["action_reward"] == pytest.approx(0.5)
    env = _make("racetrack-v0", "meta")
    assert env.unwrapped._rewards(3)["action_reward"] == 0.0


def test_highway_any_lane_count_and_config() -> None:
    env = _make("highway-v0", "continuous", config={"lanes_count": 2, "vehicles_count": 3,
                                                     "action": {"acceleration_range": [-4, 4]}})
    base = env.unwrapped
    assert len(base.road.network.graph["0"]["1"]) == 2
    assert list(base.action_type.acceleration_range) == [-4, 4]
    s = rh.support(env)
    assert s.ok and bool(s) and s.reason is None and s.lane_kinds == {"StraightLane": 2}


def test_bad_names_kinds_and_configs_are_refused_by_name() -> None:
    with pytest.raises(UnknownOptionError, match=r"expected name one of highway-v0, .*got 'parking-v0'"):
        rh.make("parking-v0")
    with pytest.raises(UnknownOptionError, match=r"expected name one of .*got 3"):
        rh.make(3)  # type: ignore[arg-type]
    with pytest.raises(UnknownOptionError, match=r"expected action 'continuous' or 'meta', got 'discrete'"):
        rh.make("highway-v0", action="discrete")
    with pytest.raises(InvalidInputError, match=r"expected config\['action'\]\['type'\] 'ContinuousAction'.*"
                                                r"got 'DiscreteMetaAction'"):
        rh.make("highway-v0", config={"action": {"type": "DiscreteMetaAction"}})
    with pytest.raises(InvalidInputError, match="expected config a dict or None, got list"):
        rh.make("highway-v0", config=[])  # type: ignore[arg-type]
    with pytest.raises(InvalidInputError, match="expected seed an int or None, got '0'"):
        rh.make("highway-v0", seed="0")  # type: ignore[arg-type]


def test_support_names_what_the_shield_cannot_model() -> None:
    env = _make("highway-v0", "continuous", config={"vehicles_count": 3})
    s = rh.support(env)
    assert s.ok and s.road and s.action and s.reason is None
    s = rh.support(_make("highway-v0", "meta", config={"vehicles_count": 3}))
    assert not s.ok and s.road and not s.action and "ContinuousAction" in s.reason
    for name in V0[1:]:
        s = rh.support(_make(name, "continuous"))
        assert not s.ok and not s.road and s.action, name
        assert "expected a straight road" in s.reason and "got lane (" in s.reason, (name, s.reason)
        assert "\n" not in s.reason
    with pytest.raises(InvalidInputError, match="expected a reset highway-env environment"):
        rh.support(object())
