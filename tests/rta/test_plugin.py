"""The pytest plugin's fixtures are available to users' suites."""

from __future__ import annotations

import numpy as np


def test_simplex_shield_fixture(simplex_shield, rta_examples) -> None:
    assert rta_examples >= 1
    shield = simplex_shield(density=1.0, seed=0)
    _, _, _, _, info = shield.step(np.array([1.0, 0.0]))  # a proposal: full throttle
    assert info["rta"]["mode"] in ("AC", "BC") and "reason" in info["rta"]
    _, _, _, _, info = shield.step(np.array([np.nan, 0.0]))  # a faulty proposal
    assert info["rta"]["mode"] == "BC" and "non-finite" in info["rta"]["reason"]
