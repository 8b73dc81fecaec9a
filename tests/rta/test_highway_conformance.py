"""The conformance measurements of highway-env's vehicles against the premises
(rta.highway.conformance), and the experimental ACs (rta.controllers.experimental) named by
campaigns without PYTHONPATH."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[2]


def test_conformance_command_line_parses() -> None:
    from rta.highway.conformance import main

    for what in ("premises", "leader-braking"):
        with pytest.raises(SystemExit) as e:
            main([what, "--help"])
        assert e.value.code == 0


@pytest.mark.slow
def test_premise_use_within_the_bounds_on_a_short_episode(tmp_path: Path) -> None:
    """ORCA-Drive drives 30 periods at density 1.5: no premise used beyond its bound, and the
    runtime check reports nothing (docs/bench/conformance.json: every use below 1)."""
    from rta.highway.conformance import main, premise_use

    out = premise_use("1.5", "0", 30)
    assert out["decisions"] > 0
    assert set(out["largest_use"]) == {"reverse_speed", "direction", "x_lower", "x_upper"}
    assert all(0.0 <= u <= 1.0 for u in out["largest_use"].values()), out["largest_use"]
    assert out["premise_check_violations"] == {}
    path = tmp_path / "c.json"
    assert main(["premises", "--densities", "1.5", "--seeds", "0", "--steps", "3", "--json", str(path)]) == 0
    assert json.loads(path.read_text())["benchmark"] == "conformance"


@pytest.mark.slow
def test_leader_braking_within_the_premise_on_a_short_episode() -> None:
    """Every sub-step recorded; no vehicle brakes harder than IDM's 6 m/s² (the premise)."""
    from rta.highway.conformance import THRESHOLDS, leader_braking

    out = leader_braking("1.5", "0", 20)
    every = out["all"]
    assert every["substeps"] > 0
    shares = every["share_braking_harder_than_mps2"]
    assert set(shares) == {f"{t:g}" for t in THRESHOLDS}
    assert all(0.0 <= s <= 1.0 for s in shares.values())
    assert every["hardest"] is None or every["hardest"]["decel_mps2"] <= 6.0 + 1e-9
    assert out["ego_leader"]["substeps"] <= every["substeps"]


def test_experimental_acs_are_controllers() -> None:
    from reach import Interval
    from rta.controllers import experimental as ex
    from rta.highway import make_env
    from rta.highway.adapter import world_from_env
    from rta.registry import check_controller
    from rta.world import WorldSet

    world = world_from_env(make_env(1.5, seed=0))
    for cls in (ex.GreedyOrcaSteering, ex.GreedyLaneKeeping, ex.ExactFollower, ex.ExactOrcaSteering,
                ex.ExactFollowerLeader5, ex.ExactFollowerLeader3):
        ctrl = cls()
        check_controller(ctrl, cls.__name__)
        a, s = ctrl.command(world)
        assert np.isfinite(a) and np.isfinite(s)
        assert ctrl.limits.accel_min_mps2 <= a <= ctrl.limits.accel_max_mps2
    box = ex.GreedyLaneKeeping().command_set(WorldSet.around(world))
    assert isinstance(box, Interval) and box.lower[0] == box.upper[0] == ex.ActuatorLimits().accel_max_mps2


def test_experimental_acs_resolve_by_name_without_pythonpath(tmp_path: Path) -> None:
    """``simplex/rta.controllers.experimental:NAME`` resolves from any directory, with no
    PYTHONPATH: the module is packaged."""
    code = ("from rta.registry import make\n"
            "c = make('simplex/rta.controllers.experimental:GreedyLaneKeeping+filter')\n"
            "print(type(c).__name__)\n"
            "from rta.registry import import_object\n"
            "print(type(import_object('rta.controllers.experimental:ExactFollower')).__name__)\n")
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    r = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, env=env, capture_output=True, text=True,
                       timeout=300)
    assert r.returncode == 0, r.stderr[-2000:]
    assert "ExactFollower" in r.stdout
