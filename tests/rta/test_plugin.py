"""The pytest plugin's fixtures are available to users' suites."""

from __future__ import annotations

import numpy as np

from rta.controllers import DUMMY_SLOW


def test_rta_examples_default(rta_examples) -> None:
    assert rta_examples == 5  # --rta-examples default


def test_simplex_shield_fixture(simplex_shield) -> None:
    shield = simplex_shield(density=1.0, seed=0)
    assert shield.env.unwrapped.config["vehicles_density"] == 1.0
    _, _, _, _, info = shield.step(np.array([1.0, 0.0]))  # a proposal: full throttle
    assert info["rta"]["mode"] in ("AC", "BC") and "reason" in info["rta"]
    _, _, _, _, info = shield.step(np.array([np.nan, 0.0]))  # a faulty proposal
    assert info["rta"]["mode"] == "BC" and "non-finite" in info["rta"]["reason"]


def test_simplex_shield_drives_with_the_given_advanced_controller(simplex_shield) -> None:
    shield = simplex_shield(density=1.0, seed=0, advanced=DUMMY_SLOW)
    sources = set()
    for _ in range(4):
        _, _, _, _, info = shield.step(None)  # no proposal: the advanced controller proposes
        sources.add(info["rta"]["source"])
        if info["rta"]["source"] == "ac":
            assert info["rta"]["command"] == [0.5, 0.0]
    assert "ac" in sources
