"""Agents with highway-env's meta-actions through the shield (``SimplexShield(action="meta")``).

(a) the conversion is highway-env's own: on real highway-v0 and Table II states, for each of the
5 meta-actions, our command before the actuator box's clip equals the ``action`` highway-env's
``MDPVehicle`` sets for the same state and targets, and so do the targets it keeps; (b) a
meta-action agent (random, and highway-env's IDM/MOBIL decisions as meta-actions) drives
seeded Table II episodes through the shield without a collision, every decision recorded;
(c) a bad meta-action is a fault the monitor names, the BC or the backup drives, nothing raises.
"""

from __future__ import annotations

import copy
from collections import Counter

import gymnasium as gym
import numpy as np
import pytest

from reach.errors import InvalidInputError, UnknownOptionError
from rta.controllers import ActuatorLimits, OrcaDrive
from rta.highway import META_ACTIONS, MetaActionController, SimplexShield, make_env

TOL = 1e-9


def _mdp_vehicle(base, ego, conv: MetaActionController):
    """highway-env's MDPVehicle at the ego's state, with the targets ``conv`` holds (its state
    before the decision), on the same road (not added to it)."""
    from highway_env.vehicle.controller import MDPVehicle

    return MDPVehicle(base.road, ego.position, ego.heading, ego.speed, target_lane_index=conv.target_lane_index,
                      target_speed=conv.target_speed, target_speeds=conv.target_speeds)


def _compare_all(base, conv: MetaActionController, worst: list[float], ego=None) -> int:
    """Every meta-action at this state (``ego``, default the env's): ours (on a copy of the
    targets) against MDPVehicle.act."""
    ego = base.vehicle if ego is None else ego
    network = base.road.network
    n = 0
    for k, name in META_ACTIONS.items():
        ours = copy.deepcopy(conv)
        ours._start(ego)  # the targets as MDPVehicle would start them (first decision after reset)
        mdp = _mdp_vehicle(base, ego, ours)
        assert tuple(mdp.target_lane_index) == ours.target_lane_index and mdp.target_speed == ours.target_speed
        by_index = copy.deepcopy(ours).raw_command(ego, network, k)
        accel, steer = ours.raw_command(ego, network, name)
        assert by_index == (accel, steer), (k, name)
        mdp.act(name)
        d = max(abs(accel - float(mdp.action["acceleration"])), abs(steer - float(mdp.action["steering"])))
        worst[0] = max(worst[0], d)
        assert d <= TOL, (name, (accel, steer), mdp.action, ego.position, ego.heading, ego.speed)
        assert tuple(mdp.target_lane_index) == ours.target_lane_index, (name, mdp.target_lane_index)
        assert float(mdp.target_speed) == ours.target_speed, (name, mdp.target_speed, ours.target_speed)
        n += 1
    return n


def _drive_and_compare(env, conv: MetaActionController, lim: ActuatorLimits, steps: int, rng) -> tuple[int, int]:
    """Drive ``env`` with the converted commands of random meta-actions (every third step a
    random continuous action instead, so the ego is off its lane's centre and heading), comparing
    all 5 meta-actions at every state. Returns (comparisons, distinct lateral offsets seen)."""
    base = env.unwrapped
    n, offsets = 0, set()
    for _ in range(steps):
        n += _compare_all(base, conv, WORST)
        lane = base.road.network.get_lane(base.vehicle.lane_index)
        offsets.add(round(float(lane.local_coordinates(base.vehicle.position)[1]), 2))
        if rng.random() < 1 / 3:
            action = rng.uniform(-1, 1, 2)
        else:
            action = lim.to_action(*conv.command(base.vehicle, base.road.network, int(rng.integers(5))))
        _, _, terminated, truncated, _ = env.step(action)
        if terminated or truncated:
            break
    return n, len(offsets)


WORST = [0.0]


@pytest.mark.parametrize("target_speeds", [None, (10.0, 15.0, 20.0)])
def test_the_conversion_is_highway_envs_mdp_vehicle_on_table2_states(target_speeds) -> None:
    n = lanes_seen = 0
    for seed, density in ((0, 1.5), (1, 2.0), (2, 1.0)):
        env = make_env(density, seed=seed)
        base = env.unwrapped
        at = base.action_type
        lim = ActuatorLimits(float(at.acceleration_range[0]), float(at.acceleration_range[1]),
                             float(at.steering_range[1]))
        conv = MetaActionController(lim, target_speeds)
        got, offsets = _drive_and_compare(env, conv, lim, 25, np.random.default_rng(seed))
        n += got
        lanes_seen += offsets
        env.close()
    print(f"Table II, target_speeds {target_speeds}: {n} state x meta-action comparisons, largest difference "
          f"{WORST[0]:.3g}")
    assert n >= 150 and lanes_seen >= 10


def test_the_conversion_is_highway_envs_mdp_vehicle_on_highway_v0_states() -> None:
    """highway-v0 itself (4 lanes, 1 Hz / 15 Hz, speeds up to 40 m/s), ContinuousAction; states
    also set by hand on its road: standing (speed 0: ``not_zero``), reversing, heading off by up
    to ±1 rad, off every lane, past the road's end."""
    import highway_env  # noqa: F401  (registers the environments)

    env = gym.make("highway-v0", config={"action": {"type": "ContinuousAction"}, "vehicles_count": 20})
    env.reset(seed=3)
    base = env.unwrapped
    at = base.action_type
    lim = ActuatorLimits(float(at.acceleration_range[0]), float(at.acceleration_range[1]), float(at.steering_range[1]))
    rng = np.random.default_rng(3)
    conv = MetaActionController(lim)
    n, _ = _drive_and_compare(env, conv, lim, 15, rng)
    ego = base.vehicle
    lanes = len(base.road.network.graph["0"]["1"])
    for i in range(40):
        ego.position = np.array([rng.uniform(0, 600), rng.uniform(-6, 4 * lanes + 6)])
        if i == 39:
            ego.position = np.array([base.road.network.get_lane(("0", "1", 0)).length + 1.0, 4.0])
        ego.heading = float(rng.uniform(-1, 1))
        ego.speed = float((0.0, -3.0, 0.004, rng.uniform(0, 40))[i % 4])
        ego.on_state_update()  # its lane_index from the new position, as highway-env's step sets it
        if i % 5 == 0:
            conv.reset()
        n += _compare_all(base, conv, WORST)
        conv.command(ego, base.road.network, int(rng.integers(5)))  # the targets move on
    env.close()
    print(f"highway-v0: {n} comparisons, largest difference {WORST[0]:.3g}")
    assert n >= 250


@pytest.mark.parametrize("name", ["racetrack-v1", "roundabout-v1", "merge-v1", "exit-v1", "intersection-v1"])
def test_the_conversion_is_highway_envs_on_curved_roads(name, vehicle_classes_restored) -> None:
    """The conversion reads the road's lanes, so it is highway-env's on curved, sine and merging
    lanes too (where the lane's heading ``TAU_PURSUIT`` ahead differs from here, and lanes end
    into their successors): states drawn on every lane of the road (any offset up to a lane
    width, heading off by up to ±0.5 rad, 0-30 m/s, some near a lane's end). The shield itself
    refuses these roads (``road_from_env``); this is the conversion only."""
    import highway_env  # noqa: F401
    from highway_env.vehicle.kinematics import Vehicle

    env = gym.make(name)
    env.reset(seed=0)
    base = env.unwrapped
    net = base.road.network
    rng = np.random.default_rng(0)
    lanes = [(f, t, i) for f, tos in net.graph.items() for t, ls in tos.items() for i in range(len(ls))]
    conv = MetaActionController(ActuatorLimits())
    before, n = WORST[0], 0
    for k in range(60):
        lane = net.get_lane(lanes[k % len(lanes)])
        s = float(lane.length - rng.uniform(0, 3)) if k % 6 == 5 else float(rng.uniform(0, lane.length))
        r = float(rng.uniform(-1, 1) * lane.width_at(s))
        ego = Vehicle(base.road, lane.position(s, r), float(lane.heading_at(s) + rng.uniform(-0.5, 0.5)),
                      float(rng.uniform(0, 30)))
        if k % 3 == 0:
            conv.reset()
        n += _compare_all(base, conv, WORST, ego)
        conv.command(ego, net, int(rng.integers(5)))
    env.close()
    print(f"{name}: {n} comparisons, largest difference {WORST[0]:.3g} (before: {before:.3g})")
    assert n == 300


def test_the_targets_persist_and_restart_as_mdp_vehicles_do() -> None:
    env = make_env(1.5, seed=0, ego_lane=0)
    base = env.unwrapped
    lim = ActuatorLimits()
    conv = MetaActionController(lim)
    ego, net = base.vehicle, base.road.network
    conv.command(ego, net, "LANE_LEFT")  # lane 0 is the leftmost: the target stays
    assert conv.target_lane_index[2] == 0
    conv.command(ego, net, "LANE_RIGHT")
    assert conv.target_lane_index[2] == 1
    accel, steer = conv.raw_command(ego, net, "IDLE")  # the target persists: still steering right
    assert conv.target_lane_index[2] == 1 and steer > 0.0
    assert conv.command(ego, net, "IDLE")[1] == pytest.approx(min(steer, lim.steering_max_rad))
    conv.command(ego, net, "FASTER")  # 20 m/s -> index 0 of (20, 25, 30), one up
    assert conv.target_speed == 25.0 and conv.raw_command(ego, net, "IDLE")[0] > lim.accel_max_mps2
    assert conv.command(ego, net, "IDLE")[0] == lim.accel_max_mps2  # clipped into the box
    conv.command(ego, net, "SLOWER")
    assert conv.target_speed == 20.0
    conv.reset()
    conv.command(ego, net, "IDLE")
    assert conv.target_lane_index[2] == 0 and conv.target_speed == 20.0
    env.close()


@pytest.mark.parametrize("bad", [{"target_speeds": (20.0,)}, {"target_speeds": (30.0, 20.0)},
                                 {"target_speeds": "fast"}, {"target_speeds": (20.0, np.nan)}])
def test_a_bad_speed_grid_is_refused(bad) -> None:
    with pytest.raises(InvalidInputError, match="target_speeds"):
        MetaActionController(ActuatorLimits(), **bad)


# -- through the shield --------------------------------------------------------------------------

def _idm_mobil_meta_action(shield: SimplexShield) -> int:
    """highway-env's IDM/MOBIL decision at this state as a meta-action: an ``IDMVehicle`` in the
    ego's place (its state, the shield's target lane, V_target = the grid's top speed) — a
    side lane that MOBIL accepts (reachable, the target lane reached) is LANE_LEFT / LANE_RIGHT,
    else IDM's acceleration: FASTER above 1 m/s², SLOWER below -1 m/s², else IDLE."""
    from highway_env.vehicle.behavior import IDMVehicle

    base = shield.env.unwrapped
    road, ego, meta = base.road, base.vehicle, shield.meta
    target = meta.target_lane_index or ego.lane_index
    idm = IDMVehicle(road, ego.position, ego.heading, ego.speed, target_lane_index=target,
                     target_speed=float(meta.target_speeds[-1]))
    i = road.vehicles.index(ego)
    road.vehicles[i] = idm  # its neighbours are the others, not the ego
    try:
        if tuple(idm.lane_index) == tuple(target):
            for side in road.network.side_lanes(idm.lane_index):
                if road.network.get_lane(side).is_reachable_from(idm.position) and idm.mobil(side):
                    return 0 if side[2] < idm.lane_index[2] else 2
        front, rear = road.neighbour_vehicles(idm, idm.lane_index)
        acc = idm.acceleration(idm, front, rear)
    finally:
        road.vehicles[i] = ego
    return 3 if acc > 1.0 else (4 if acc < -1.0 else 1)


def _episodes(agent: str, seeds, steps: int, target_speeds=None, density: float = 1.5) -> dict:
    """Shielded episodes of a meta-action agent; the figures and the checks of every decision."""
    sources, collisions, n, speeds = Counter(), 0, 0, []
    for seed in seeds:
        sh = SimplexShield(make_env(density, seed=seed), OrcaDrive(), action="meta", target_speeds=target_speeds)
        assert sh.action_space == gym.spaces.Discrete(5)
        sh.reset(seed=seed)
        sh.action_space.seed(seed)
        for _ in range(steps):
            a = sh.action_space.sample() if agent == "random" else _idm_mobil_meta_action(sh)
            _, _, terminated, truncated, info = sh.step(a)
            r = info["rta"]
            assert r["source"] in ("ac", "orca-drive", "backup", "creep", "orca-filtered"), r
            assert r["guarantee"] in ("holds", "outside"), r
            assert sh.last_decision.ac_fault is None, sh.last_decision.ac_fault  # a good meta-action is no fault
            assert r["meta_action"]["target_lane_index"] is not None
            sources[r["source"]] += 1
            speeds.append(float(sh.env.unwrapped.vehicle.speed))
            n += 1
            if "collision" in r:
                collisions += 1
            if terminated or truncated:
                break
        sh.close()
    share = sources["ac"] / max(n, 1)
    print(f"{agent} meta-action agent, seeds {list(seeds)}, target_speeds {target_speeds}: {n} decisions, "
          f"{collisions} collisions, mean speed {np.mean(speeds):.1f} m/s, AC share {share:.0%} {dict(sources)}")
    return {"n": n, "collisions": collisions, "share": share, "sources": sources}


def test_a_random_meta_action_agent_drives_through_the_shield() -> None:
    got = _episodes("random", (0, 1, 2), 40)
    assert got["collisions"] == 0 and got["n"] >= 100
    assert got["sources"]["ac"] > 0  # the monitor lets some of its meta-actions drive


def test_idm_mobil_decisions_as_meta_actions_drive_through_the_shield() -> None:
    got = _episodes("idm-mobil", (0, 1), 40, target_speeds=(10.0, 15.0, 20.0))
    assert got["collisions"] == 0 and got["n"] >= 60
    assert got["share"] >= 0.5, got  # a gentle agent drives


@pytest.fixture(scope="module")
def meta_shield():
    sh = SimplexShield(make_env(1.5, seed=0), OrcaDrive(), action="meta")
    sh.reset(seed=0)
    return sh


@pytest.mark.parametrize("bad,named", [(7, "7: expected a meta-action"), (-1, "-1: expected a meta-action"),
                                       (1.5, "1.5: expected a meta-action"), ("LEFT", "'LEFT': expected"),
                                       (True, "True: expected"), (np.array([1, 2]), "got 2 values"),
                                       (np.array(2.0), "got float64")])
def test_a_bad_meta_action_is_a_fault_and_the_bc_drives(meta_shield, bad, named) -> None:
    before = meta_shield.meta.state()
    _, _, _, _, info = meta_shield.step(bad)
    dec = meta_shield.last_decision
    assert dec.ac_fault is not None and named in dec.ac_fault, dec.ac_fault
    assert info["rta"]["source"] in ("orca-drive", "backup", "creep") and named in info["rta"]["reason"]
    assert meta_shield.meta.state() == before or before["target_lane_index"] is None  # the targets unchanged


@pytest.mark.parametrize("good", [0, np.int64(2), np.array(3), np.array([4]), "IDLE", "LANE_LEFT"])
def test_a_meta_action_by_index_numpy_or_name_is_no_fault(meta_shield, good) -> None:
    meta_shield.step(good)
    assert meta_shield.last_decision.ac_fault is None


def test_the_shield_refuses_what_it_cannot_take() -> None:
    env = make_env(1.5, seed=0)
    with pytest.raises(UnknownOptionError, match="expected action 'continuous' or 'meta'"):
        SimplexShield(env, OrcaDrive(), action="discrete")
    with pytest.raises(InvalidInputError, match="target_speeds only with action='meta'"):
        SimplexShield(env, OrcaDrive(), target_speeds=(10, 20))
    sh = SimplexShield(env, OrcaDrive(), action="meta")
    with pytest.raises(InvalidInputError, match="expected a proposed meta-action"):
        sh.step(None)
    sh.close()


def test_reset_restarts_the_targets_and_sb3_dqn_learns_through_it() -> None:
    from stable_baselines3 import DQN

    sh = SimplexShield(make_env(1.5, seed=1), OrcaDrive(), action="meta")
    sh.reset(seed=1)
    sh.step(2)
    sh.step(3)
    assert sh.meta.target_lane_index is not None
    sh.reset(seed=1)
    assert sh.meta.target_lane_index is None and sh.meta.target_speed is None
    model = DQN("MlpPolicy", sh, learning_starts=8, buffer_size=64, batch_size=8, train_freq=4, seed=0,
                device="cpu")
    model.learn(total_timesteps=16)
    action, _ = model.predict(sh.reset(seed=1)[0], deterministic=True)
    sh.step(action)
    assert sh.last_decision.ac_fault is None
    sh.close()
