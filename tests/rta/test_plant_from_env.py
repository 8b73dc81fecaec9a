"""The shield reads the plant from the environment it wraps: highway-v0's defaults (policy
1 Hz, simulation 15 Hz, 4 lanes, 50 vehicles) are modelled — the monitor reaches over the
environment's period with its sub-steps — and what the model does not cover is refused at
construction with a typed error."""

from __future__ import annotations

import gymnasium as gym
import highway_env  # noqa: F401  (registers highway-v0)
import numpy as np
import pytest
from highway_env.vehicle.behavior import IDMVehicle

import rta
from reach.errors import InvalidInputError, UnknownOptionError
from rta.controllers import OrcaDrive
from rta.monitor import BrakeInLane, RuntimeMonitor

CONTINUOUS = {"action": {"type": "ContinuousAction"}}


def _highway_v0(**config: object) -> gym.Env:
    env = gym.make("highway-v0", config={**CONTINUOUS, **config})
    env.reset(seed=0)
    return env


def _orca_for_defaults() -> OrcaDrive:
    return OrcaDrive(period_s=1.0, substeps=15, lanes=4)  # highway-v0: 1 Hz / 15 Hz, 4 lanes


def _off_road(env: gym.Env) -> bool:
    """The ego's footprint (highway-env's own polygon) leaves the road between the outer lane edges."""
    base = env.unwrapped
    w = base.road.network.graph["0"]["1"][0].width
    ys = base.vehicle.polygon()[:, 1]
    return bool(ys.min() < -w / 2 - 1e-9 or ys.max() > (base.config["lanes_count"] - 0.5) * w + 1e-9)


def _random_agent_episodes(seeds: range, steps: int) -> list[dict]:
    out = []
    for seed in seeds:
        env = _highway_v0()
        sh = rta.SimplexShield(env, _orca_for_defaults())
        sh.reset(seed=seed)
        rng = np.random.default_rng(seed)
        rec = {"seed": seed, "steps": 0, "collisions": 0, "off_road": 0, "reports": 0}
        for _ in range(steps):
            _, _, terminated, truncated, info = sh.step(rng.uniform(-1.0, 1.0, size=2))
            rec["steps"] += 1
            rec["collisions"] += int(env.unwrapped.vehicle.crashed)
            rec["off_road"] += int(_off_road(env))
            rec["reports"] += len(info["rta"]["assumption_violations"])
            if terminated or truncated:
                break
        sh.close()
        out.append(rec)
    return out


def test_highway_v0_defaults_are_modelled() -> None:
    """1 Hz / 15 Hz: the monitor's period, sub-steps, backup, road, ego size and actuator box
    are the environment's, and every flowpipe of a decision reaches over 1 s in 15 sub-steps."""
    env = _highway_v0()
    sh = rta.SimplexShield(env, _orca_for_defaults())
    m = sh.monitor
    assert (sh.period_s, sh.substeps) == (1.0, 15)
    assert (m.period_s, m.substeps, m.backup.period_s) == (1.0, 15, 1.0)
    assert m.spec.lanes == 4 and m.spec.reaction_s == 1.0
    assert (m.params.length_m, m.params.width_m) == (5.0, 2.0)
    assert m.limits.steering_max_rad == pytest.approx(np.pi / 4)  # highway-v0's steering range
    sh.reset(seed=0)
    sh.step(np.zeros(2))
    fps = sh.last_decision.flowpipes
    assert fps
    for name, fp in fps.items():
        assert (fp.policy_period_s, fp.substeps) == (1.0, 15), name
        assert np.allclose(np.diff(fp.times_s), 1.0 / 15), name
    sh.close()


def test_table2_plant_is_unchanged() -> None:
    """The Table II scenario (2 Hz / 10 Hz, 3 lanes) keeps the monitor it had: 0.5 s, 5 sub-steps."""
    sh = rta.SimplexShield(rta.make_env(1.5, seed=0), OrcaDrive())
    m = sh.monitor
    assert (m.period_s, m.substeps, m.backup) == (0.5, 5, BrakeInLane())
    assert m.spec == rta.SafetySpec(lanes=3)
    sh.close()


def test_a_random_agent_on_highway_v0_defaults_neither_crashes_nor_leaves_the_road() -> None:
    """2 seeds x 20 steps (20 s each) of a uniformly random agent through the shield: before the
    plant was read, the monitor reached over 0.5 s at 10 Hz while each action was held 1 s at
    15 Hz, and the ego left the road."""
    recs = _random_agent_episodes(range(2), 20)
    assert sum(r["steps"] for r in recs) >= 30, recs
    assert sum(r["collisions"] for r in recs) == 0, recs
    assert sum(r["off_road"] for r in recs) == 0, recs


@pytest.mark.slow
def test_a_random_agent_on_highway_v0_defaults_six_seeds() -> None:
    recs = _random_agent_episodes(range(6), 40)
    assert sum(r["collisions"] for r in recs) == 0, recs
    assert sum(r["off_road"] for r in recs) == 0, recs


@pytest.mark.parametrize("cls", ["LinearVehicle", "AggressiveVehicle"])
def test_another_vehicle_class_is_refused(cls: str) -> None:
    env = _highway_v0(other_vehicles_type=f"highway_env.vehicle.behavior.{cls}", vehicles_count=5)
    with pytest.raises(UnknownOptionError, match=rf"expected other_vehicles_type "
                                                 rf"'highway_env.vehicle.behavior.IDMVehicle'.*got '.*{cls}'"):
        rta.SimplexShield(env, _orca_for_defaults())


def test_changed_idm_class_parameters_are_refused(monkeypatch: pytest.MonkeyPatch) -> None:
    env = _highway_v0(vehicles_count=5)
    monkeypatch.setattr(IDMVehicle, "TIME_WANTED", 0.5)
    with pytest.raises(InvalidInputError, match=r"expected IDMVehicle.TIME_WANTED = 1.5 .*got 0.5"):
        rta.SimplexShield(env, _orca_for_defaults())


def test_a_changed_vehicle_on_the_road_is_refused() -> None:
    env = _highway_v0(vehicles_count=5)
    other = env.unwrapped.road.vehicles[1]
    other.COMFORT_ACC_MIN = -9.0  # one vehicle brakes harder than IDM's default
    with pytest.raises(InvalidInputError, match=r"other vehicle 0's COMFORT_ACC_MIN = -5.0 .*got -9.0"):
        rta.SimplexShield(env, _orca_for_defaults())


@pytest.mark.parametrize("policy,sim,shown", [(2, 15, "15 Hz / 2 Hz = 7.5"), (4, 10, "10 Hz / 4 Hz = 2.5")])
def test_a_non_integer_frequency_ratio_is_refused(policy: int, sim: int, shown: str) -> None:
    env = _highway_v0(policy_frequency=policy, simulation_frequency=sim, vehicles_count=5)
    with pytest.raises(InvalidInputError, match=rf"simulation_frequency / policy_frequency an integer.*{shown}"):
        rta.SimplexShield(env, OrcaDrive(period_s=1.0 / policy, substeps=sim // policy, lanes=4))


def test_an_orca_drive_for_another_plant_is_refused() -> None:
    """ORCA-Drive's Table II config (0.5 s, 5 sub-steps, 3 lanes) on highway-v0's defaults: the
    error names what to build it with."""
    env = _highway_v0(vehicles_count=5)
    with pytest.raises(InvalidInputError, match=r"period_s=1.0, substeps=15, lanes=4\), got period_s=0.5, "
                                                r"substeps=5, lanes=3"):
        rta.SimplexShield(env, OrcaDrive())


def test_the_monitor_refuses_a_backup_of_another_period() -> None:
    with pytest.raises(InvalidInputError, match=r"backup's period_s to be period_s = 1.0 s, got 0.5 s"):
        RuntimeMonitor(None, OrcaDrive(), backup=BrakeInLane(), period_s=1.0, substeps=15)
    with pytest.raises(InvalidInputError, match=r"expected substeps an int >= 1, got 0"):
        RuntimeMonitor(None, OrcaDrive(), substeps=0)
    m = RuntimeMonitor(None, OrcaDrive(), period_s=1.0, substeps=15)
    assert (m.period_s, m.substeps, m.backup.period_s) == (1.0, 15, 1.0)


def test_the_road_is_read_from_the_environment_or_refused(vehicle_classes_restored) -> None:
    """``road_from_env``: the environment's lanes as a Road (Table II's 3, highway-v0's 4), a
    road of other lanes (a circular track) refused with the lane named."""
    import gymnasium as gym

    from rta.highway import make_env
    from rta.highway.adapter import road_from_env
    from rta.road import Road

    env = make_env(1.0, seed=0)
    assert road_from_env(env) == Road(3, 4.0)
    env.close()
    env = gym.make("highway-v0", config={"action": {"type": "ContinuousAction"}})
    env.reset(seed=0)
    assert road_from_env(env) == Road(int(env.unwrapped.config["lanes_count"]), 4.0)
    env.close()
    # every other road highway-env ships: a typed one-line error naming the lane, never a
    # traceback from reading a lane of another type, never a run with a wrong road
    for name, kind in (("racetrack-v0", "CircularLane"), ("intersection-v0", "StraightLane"),
                       ("exit-v0", "CircularLane"), ("merge-v0", "StraightLane"), ("roundabout-v0", "CircularLane"),
                       ("u-turn-v0", "StraightLane"), ("lane-keeping-v0", "SineLane")):
        env = gym.make(name)
        env.reset(seed=0)
        with pytest.raises(InvalidInputError, match=f"expected a straight road .* got lane .*: {kind} from "):
            road_from_env(env)
        env.close()
