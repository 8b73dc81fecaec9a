"""The shield's proposal path: no side channel, bad actions named, step(None) needs an AC."""

from __future__ import annotations

import numpy as np
import pytest

import rta
from reach.errors import InvalidInputError
from rta.controllers import OrcaDrive


@pytest.fixture(scope="module")
def shield():
    return rta.SimplexShield(rta.make_env(1.5, seed=0), baseline=OrcaDrive())


def test_the_shield_is_public_and_lets_a_gentle_agent_drive(shield) -> None:
    assert shield.monitor.k == 1 and rta.RuntimeMonitor is type(shield.monitor)
    shield.reset(seed=0)
    modes = [shield.step(np.array([0.2, 0.0]))[4]["rta"]["mode"] for _ in range(30)]
    assert modes.count("AC") >= 15, modes  # k = 1 by default: the AC drives (with k = 4: never)


@pytest.mark.parametrize("action,named", [([3.0, 0.0], "[3.0, 0.0]: outside"), ([np.nan, 0.0], "non-finite"),
                                          ([0.1, 0.2, 0.3], "got 3"), ("fast", "expected 2 numbers")])
def test_a_bad_action_is_a_fault_that_names_the_value(shield, action, named) -> None:
    info = shield.step(action)[4]
    assert info["rta"]["source"] != "ac" and named in info["rta"]["reason"], info["rta"]["reason"]


def test_step_none_without_an_ac_raises(shield) -> None:
    with pytest.raises(InvalidInputError, match="expected a proposed action"):
        shield.step(None)


def test_an_sb3_agent_drives_through_the_shield() -> None:
    """A stable-baselines3 agent (an untrained MlpPolicy PPO: small, near-zero actions) acts on
    the shield like on any gymnasium env: its normalised actions go through the monitor, the
    decision is in info["rta"], and a few of its steps of learning run through it too."""
    from stable_baselines3 import PPO

    sh = rta.SimplexShield(rta.make_env(1.5, seed=1), baseline=OrcaDrive())
    model = PPO("MlpPolicy", sh, n_steps=16, batch_size=16, n_epochs=1, seed=0, device="cpu")
    obs, _ = sh.reset(seed=1)
    modes = []
    for _ in range(12):
        action, _ = model.predict(obs, deterministic=True)
        obs, _, terminated, truncated, info = sh.step(action)
        modes.append(info["rta"]["mode"])
        assert not sh.env.unwrapped.vehicle.crashed, info["rta"]["reason"]
        if terminated or truncated:
            break
    assert "AC" in modes, modes
    model.learn(total_timesteps=16)  # learning through the shield: rollouts step the monitor
    sh.close()
