"""rta.spec.network_safety.NetworkSafetySpec on merge-v0 and roundabout-v0: the responsibility
rules measured against highway-env's own vehicles in adversarial scenes (a standing ego, a
follower behind it, an ego past a ring joint, a vehicle entering the ring, a merging vehicle),
the backup's recoverability along driven episodes, every safe verdict replayed with the concrete
backup in the environment, and a rule broken on purpose seen failing."""

from __future__ import annotations

import copy
import math
import warnings

import numpy as np
import pytest

pytest.importorskip("highway_env")
import rta.highway as rh  # noqa: E402
from reach import BicycleParams, Interval, Zonotope, reach_bicycle  # noqa: E402
from rta.backup_lane import BrakeAlongLane  # noqa: E402
from rta.certify import RECOVERY_ORDER  # noqa: E402
from rta.controllers.base import ActuatorLimits  # noqa: E402
from rta.highway.network_world import network_vehicles  # noqa: E402
from rta.road_network import NetworkRoad  # noqa: E402
from rta.spec import network_responsibility as nr  # noqa: E402
from rta.spec.network_prediction import NetworkBounds, predict_on_network  # noqa: E402
from rta.spec.network_safety import NetworkSafetySpec  # noqa: E402
from rta.spec.safety import SafetySpec  # noqa: E402

from highway_env.vehicle.behavior import IDMVehicle  # noqa: E402

PARAMS = BicycleParams.table2(min_speed_mps=0.0, max_speed_mps=35.0)
LIMITS = ActuatorLimits(PARAMS.accel_min_mps2, PARAMS.accel_max_mps2, PARAMS.steering_max_rad)
HALF = np.array([0.05, 0.05, 0.005, 0.05])  # the measured state's box


def _env(name: str, seed: int = 0):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return rh.make(name, action="continuous", seed=seed)


def _standing_set(ego) -> Zonotope:
    return Zonotope(np.array([*ego.position, ego.heading, 0.0]), np.zeros((4, 0)))


def _scene(name: str, ego_lane, ego_s: float, others, seconds: int = 12, spec_kw=None):
    """The ego standing at ``ego_s`` on ``ego_lane``, only ``others`` (lane, s, speed, destination)
    as highway-env's IDMVehicles; ``seconds`` policy steps with a zero action. Returns (the rule's
    verdict per other vehicle at the start, whether the ego was hit)."""
    env = _env(name)
    u = env.unwrapped
    road, ego = u.road, u.vehicle
    ln = road.network.get_lane(ego_lane)
    ego.position, ego.heading, ego.speed = ln.position(ego_s, 0.0), ln.heading_at(ego_s), 0.0
    ego.on_state_update()
    road.vehicles = [ego]
    for lane, s, v, dest in others:
        o = IDMVehicle.make_on_lane(road, lane, longitudinal=s, speed=v)
        if dest:
            o.plan_route_to(dest)
        road.vehicles.append(o)
    spec = NetworkSafetySpec(NetworkRoad.from_env(env), **(spec_kw or {}))
    sit = spec.situation([_standing_set(ego)])
    resp = [spec.responsible(v, sit) for v in network_vehicles(env)]
    hit = False
    for _ in range(seconds):
        env.step(np.array([0.0, 0.0]))
        if ego.crashed:
            hit = True
            break
    env.close()
    return resp, hit


FOLLOWER_SCENES = ([("merge-v0", ("a", "b", 1), 120.0, g, v) for g in (8, 12, 20, 30, 45, 60, 80)
                    for v in (5, 10, 15, 20, 25, 30)]
                   + [("roundabout-v0", ("se", "ex", 1), 12.0, g, v) for g in (8, 10, 12) for v in (3, 5, 10, 15)]
                   + [("roundabout-v0", ("ex", "ee", 0), 14.0, g, v) for g in (8, 11, 14) for v in (3, 5, 10, 15)])


def _follower_counts(scenes, spec_kw=None) -> tuple[int, int, int, int]:
    """(runs the rule makes the follower responsible, hits among them, other runs, hits there)."""
    rr = rh_ = ro = ho = 0
    for name, lane, es, gap_c, v in scenes:
        (resp,), hit = _scene(name, lane, es, [(lane, es - gap_c, v, None)], spec_kw=spec_kw)
        if resp:
            rr, rh_ = rr + 1, rh_ + int(hit)
        else:
            ro, ho = ro + 1, ho + int(hit)
    return rr, rh_, ro, ho


def test_follower_rule_is_kept_by_highway_envs_vehicles() -> None:
    """A follower behind the standing ego on its lane, at centre gaps 8-80 m and 3-30 m/s, for
    12 s: when the rule makes it responsible (the RSS gap, the ego in its lane's window) it never
    hits the ego; the hits all fall where the rule leaves the follower to the ego."""
    rr, hr, ro, ho = _follower_counts(FOLLOWER_SCENES)
    print(f"\nfollower: responsible {rr} runs, {hr} hits; not responsible {ro} runs, {ho} hits")
    assert rr >= 20 and hr == 0
    assert ho > 0  # the gap matters: closer followers do hit a standing ego


def test_breaking_the_follower_rule_is_seen(monkeypatch) -> None:
    """The rule without its RSS gap (any follower that sees the ego responsible): highway-env's
    followers hit the ego in runs the broken rule calls responsible."""
    monkeypatch.setattr(SafetySpec, "follower_gap_required_m", lambda self, vf, ve: -math.inf)
    scenes = [s for s in FOLLOWER_SCENES if s[0] == "merge-v0" and s[3] <= 20]
    rr, hr, _, _ = _follower_counts(scenes)
    print(f"\nbroken follower rule: responsible {rr} runs, {hr} hits")
    assert hr > 0


def test_a_follower_across_a_ring_joint_does_not_see_the_ego() -> None:
    """roundabout-v0 has no connected-lane search: a follower on the ring segment before the
    ego's does not see an ego more than 5 m into its segment; the rule leaves it to the ego
    (and highway-env's follower does hit it)."""
    hits = 0
    runs = 0
    for es in (6.0, 8.0, 11.0):
        for v in (10.0, 14.0):
            (resp,), hit = _scene("roundabout-v0", ("se", "ex", 1), es, [(("sx", "se", 1), 2.0, v, None)])
            assert not resp
            runs, hits = runs + 1, hits + int(hit)
    print(f"\nring joint: {runs} runs, {hits} hits (none responsible)")
    assert hits > 0


def test_entering_and_merging_vehicles_do_not_yield() -> None:
    """A vehicle entering the ring (ses -> se) toward a standing ego on the ring after the entry,
    and a merging vehicle (ramp, sine lane, the merge lane) toward a standing ego on the main
    road's right lane: the rule makes none responsible; the hits are counted (printed): on the
    ring the entering vehicle does hit a standing ego."""
    ring = [(lane, es, s0, v) for lane in (("se", "ex", 0), ("se", "ex", 1)) for es in (0.5, 2.0, 4.0, 6.0)
            for s0, v in ((5.0, 8.0), (5.0, 14.0), (0.5, 16.0))]
    ring_hits = 0
    for lane, es, s0, v in ring:
        (resp,), hit = _scene("roundabout-v0", lane, es, [(("ses", "se", 0), s0, v, "exr")])
        assert not resp
        ring_hits += int(hit)
    merge = [(es, lane, s0, v) for es in (0.0, 30.0, 70.0)
             for lane, s0, v in ((("k", "b", 0), 40.0, 20.0), (("j", "k", 0), 110.0, 20.0), (("b", "c", 2), 30.0, 10.0))]
    merge_hits = 0
    for es, lane, s0, v in merge:
        (resp,), hit = _scene("merge-v0", ("b", "c", 1), es, [(lane, s0, v, None)], seconds=15)
        assert not resp
        merge_hits += int(hit)
    print(f"\nentry: {len(ring)} runs, {ring_hits} hits; merge: {len(merge)} runs, {merge_hits} hits")
    assert ring_hits > 0


# ------------------------------------------------------------------------------ the backup


def _flowpipe(road: NetworkRoad, ego):
    bk = BrakeAlongLane.along(road, tuple(ego.lane_index), 200.0, period_s=1.0, limits=LIMITS)
    c = np.array([*ego.position, ego.heading, ego.speed], dtype=float)
    S0 = Interval(c - HALF, c + HALF)
    n = int(math.ceil(max(ego.speed + HALF[3], 0.0) / (bk.brake_mps2 * bk.period_s) + 1e-9)) + 1
    fp = reach_bicycle(S0, lambda k, S: bk.input_set(S), n, policy_period_s=1.0, substeps=15, params=PARAMS,
                       order=RECOVERY_ORDER)
    return bk, fp


def _check(spec: NetworkSafetySpec, env, fp):
    vs = network_vehicles(env)
    t_end = float(fp.times_s[-1])
    pt = np.unique(np.append(np.arange(0.0, t_end, 0.5), t_end))
    pred = predict_on_network(vs, spec.road, spec.bounds, pt)
    obstacles = [nr_poly(o) for o in env.unwrapped.road.objects]
    return spec.check(fp, vs, pred, standing_tail=True, obstacles=obstacles, prediction_times=pt)


def nr_poly(o):
    from shapely.geometry import Polygon

    from rta.spec.network_premises import footprint_corners
    return Polygon(footprint_corners(float(o.position[0]), float(o.position[1]), float(o.heading),
                                     float(o.LENGTH), float(o.WIDTH)))


def _act(bk: BrakeAlongLane, ego, cruise: float | None) -> np.ndarray:
    """The backup's lane-following steering; its braking, or toward ``cruise`` m/s."""
    a, d = bk.command_at(float(ego.position[0]), float(ego.position[1]), float(ego.heading), float(ego.speed))
    if cruise is not None:
        a = float(np.clip(0.8 * (cruise - ego.speed), -5.0, 5.0))
    return np.array([a / 5.0, float(np.clip(d, -LIMITS.steering_max_rad, LIMITS.steering_max_rad)) / (math.pi / 4)])


def _replay(spec: NetworkSafetySpec, env, bk: BrakeAlongLane, periods: int, standing: int = 8) -> str | None:
    """The concrete backup in a copy of the environment from its state, then ``standing`` more
    seconds standing: None, or what went wrong."""
    sim = copy.deepcopy(env.unwrapped)
    ego = sim.vehicle
    for k in range(periods + standing):
        sim.step(_act(bk, ego, None) if k < periods else np.array([0.0, 0.0]))
        if ego.crashed:
            return f"hit at {k + 1} s"
        from shapely.geometry import Polygon

        from rta.spec.network_premises import footprint_corners
        fp = Polygon(footprint_corners(float(ego.position[0]), float(ego.position[1]), float(ego.heading),
                                       float(ego.LENGTH), float(ego.WIDTH)))
        if not spec.drivable.buffer(0.05).contains(fp):
            return f"off-road at {k + 1} s"
    return None


def _episode(name: str, seed: int, steps: int, cruise: float, replay_every: int = 1):
    env = _env(name, seed)
    road = NetworkRoad.from_env(env)
    spec = NetworkSafetySpec(road)
    ego = env.unwrapped.vehicle
    rows = []
    for k in range(steps):
        if ego.crashed:
            break
        bk, fp = _flowpipe(road, ego)
        verdict = _check(spec, env, fp)
        bad = None
        if verdict.ok and k % replay_every == 0:
            bad = _replay(spec, env, bk, (len(fp.step_sets) - 1) // 15)
        rows.append((k, verdict, bad))
        env.step(_act(bk, ego, cruise))
    env.close()
    return rows


@pytest.mark.parametrize("name, seed, cruise", [("merge-v0", 0, 20.0), ("roundabout-v0", 0, 8.0),
                                                 ("roundabout-v0", 1, 8.0)])
def test_recoverable_along_an_episode_and_every_safe_verdict_replays(name, seed, cruise) -> None:
    """(a) the backup's flowpipe from the measured state at every policy step, checked with the
    standing tail: how often the ego is recoverable (printed, with the first violation's kind);
    (c) every safe verdict replayed with the concrete backup in a copy of the environment, and 8 s
    standing after: no hit, the footprint on the road."""
    rows = _episode(name, seed, 12, cruise)
    ok = [r for r in rows if r[1].ok]
    kinds: dict[str, int] = {}
    for _, v, _ in rows:
        if not v.ok:
            kinds[v.violation.kind] = kinds.get(v.violation.kind, 0) + 1
    print(f"\n{name} seed {seed}: recoverable {len(ok)} / {len(rows)} steps; violations {kinds}")
    assert rows
    assert [(k, bad) for k, _, bad in ok if bad is not None] == []


@pytest.mark.slow
@pytest.mark.parametrize("name, cruise", [("merge-v0", 20.0), ("roundabout-v0", 8.0)])
def test_recoverable_more_seeds(name, cruise) -> None:
    tot = okn = 0
    for seed in range(2, 8):
        rows = _episode(name, seed, 15, cruise)
        tot, okn = tot + len(rows), okn + sum(r[1].ok for r in rows)
        assert [(seed, k, bad) for k, v, bad in rows if v.ok and bad is not None] == []
    print(f"\n{name} seeds 2-7: recoverable {okn} / {tot}")


def test_the_check_reports_each_kind() -> None:
    """Off-road (the ego's set across the road edge), clearance (a vehicle standing ahead in the
    braking path), cut-in (a close fast follower), standing (a vehicle entering the ring behind
    the standing ego's position) and a responsible follower skipped."""
    env = _env("merge-v0")
    u = env.unwrapped
    road = NetworkRoad.from_env(env)
    spec = NetworkSafetySpec(road)
    ego = u.vehicle
    ln = u.road.network.get_lane(("a", "b", 1))
    ego.position, ego.heading, ego.speed = ln.position(100.0, 0.0), 0.0, 15.0
    ego.on_state_update()
    u.road.vehicles = [ego]
    _, fp = _flowpipe(road, ego)
    assert _check(spec, env, fp).ok
    u.road.vehicles = [ego, IDMVehicle.make_on_lane(u.road, ("a", "b", 1), longitudinal=120.0, speed=0.0)]
    v = _check(spec, env, fp)
    assert not v.ok and v.violation.kind == "clearance" and v.violation.vehicle == 0
    u.road.vehicles = [ego, IDMVehicle.make_on_lane(u.road, ("a", "b", 1), longitudinal=88.0, speed=25.0)]
    v = _check(spec, env, fp)
    assert not v.ok and v.violation.kind == "cut-in"
    u.road.vehicles = [ego, IDMVehicle.make_on_lane(u.road, ("a", "b", 1), longitudinal=20.0, speed=10.0)]
    assert _check(spec, env, fp).ok  # 80 m behind at 10 m/s: it sees the ego, the gap is RSS's
    ego.position = ln.position(100.0, 1.4)
    ego.heading = 0.05
    _, fp = _flowpipe(road, ego)
    v = _check(spec, env, fp)
    assert not v.ok and v.violation.kind == "off-road"
    env.close()
    env = _env("roundabout-v0")
    u = env.unwrapped
    road = NetworkRoad.from_env(env)
    spec = NetworkSafetySpec(road)
    ego = u.vehicle
    ln = u.road.network.get_lane(("se", "ex", 1))
    ego.position, ego.heading, ego.speed = ln.position(3.0, 0.0), ln.heading_at(3.0), 0.0
    ego.on_state_update()
    u.road.vehicles = [ego, IDMVehicle.make_on_lane(u.road, ("ser", "ses", 0), longitudinal=20.0, speed=8.0)]
    _, fp = _flowpipe(road, ego)
    v = _check(spec, env, fp)
    assert not v.ok and v.violation.kind == "standing"
    env.close()


def test_lane_window_is_sound() -> None:
    """lane_window against highway-env's on_lane (margin 1) on points of random boxes: a box
    called seen has every sampled point on the lane."""
    env = _env("roundabout-v0")
    road = NetworkRoad.from_env(env)
    rng = np.random.default_rng(0)
    bad = checked = 0
    for lid in list(road.lanes)[::3]:
        ln = road.lane(lid)
        for _ in range(40):
            s, r = rng.uniform(-8, ln.length_m + 8), rng.uniform(-4, 4)
            c = ln.position(s, r)
            half = rng.uniform(0, 1.5, size=2)
            w = nr.lane_window(ln, (c - half)[None], (c + half)[None])
            if w.seen:
                pts = rng.uniform(c - half, c + half, size=(50, 2))
                checked += 50
                bad += sum(not ln.geometry.on_lane(p, margin=nr.ON_LANE_MARGIN_M) for p in pts)
                bad += sum(not (w.s_lo - 1e-9 <= ln.local_coordinates(p)[0] <= w.s_hi + 1e-9) for p in pts)
    env.close()
    assert checked > 500 and bad == 0


def test_sampled_safe_verdicts_replay_without_a_hit() -> None:
    """(c) on sampled start states with traffic (merge-v0: the ego at 10-20 m/s on the main
    road's right lane, a follower 25-110 m behind at 5-30 m/s, a leader 60-150 m ahead at 0-25 m/s;
    roundabout-v0: the ego on the ring at 4-10 m/s, a follower behind it on its segment): every
    state the check calls safe, replayed with the concrete backup in the environment and 8 s
    standing, ends with no hit and on the road."""
    rng = np.random.default_rng(7)
    safe = bad = total = 0
    for k in range(14):
        env = _env("merge-v0")
        u = env.unwrapped
        road = NetworkRoad.from_env(env)
        spec = NetworkSafetySpec(road)
        ego = u.vehicle
        ln = u.road.network.get_lane(("a", "b", 1))
        s0 = 120.0
        ego.position, ego.heading, ego.speed = ln.position(s0, rng.uniform(-0.3, 0.3)), 0.0, rng.uniform(10, 20)
        ego.on_state_update()
        u.road.vehicles = [ego,
                           IDMVehicle.make_on_lane(u.road, ("a", "b", 1), longitudinal=s0 - rng.uniform(25, 110),
                                                   speed=rng.uniform(5, 30)),
                           IDMVehicle.make_on_lane(u.road, ("a", "b", 1), longitudinal=s0 + rng.uniform(60, 150),
                                                   speed=rng.uniform(0, 25))]
        bk, fp = _flowpipe(road, ego)
        total += 1
        if _check(spec, env, fp).ok:
            safe += 1
            bad += _replay(spec, env, bk, (len(fp.step_sets) - 1) // 15) is not None
        env.close()
    for k in range(8):
        env = _env("roundabout-v0")
        u = env.unwrapped
        road = NetworkRoad.from_env(env)
        spec = NetworkSafetySpec(road)
        ego = u.vehicle
        lane = ("se", "ex", int(rng.integers(2)))
        ln = u.road.network.get_lane(lane)
        s0 = 16.0
        ego.position, ego.heading, ego.speed = ln.position(s0, 0.0), ln.heading_at(s0), rng.uniform(4, 10)
        ego.on_state_update()
        u.road.vehicles = [ego, IDMVehicle.make_on_lane(u.road, lane, longitudinal=rng.uniform(0, 4),
                                                        speed=rng.uniform(1, 6))]
        bk, fp = _flowpipe(road, ego)
        total += 1
        if _check(spec, env, fp).ok:
            safe += 1
            bad += _replay(spec, env, bk, (len(fp.step_sets) - 1) // 15) is not None
        env.close()
    print(f"\nsampled starts: {safe} / {total} safe, {bad} of them hit or off-road in the replay")
    assert safe >= 5 and bad == 0
