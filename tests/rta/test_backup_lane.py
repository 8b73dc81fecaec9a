"""rta.backup_lane.BrakeAlongLane: the set version contains the concrete command (computed by
highway-env's own lane coordinates) of every sampled state, vertices included, on circular lanes
of radius 10-200 m either way, sine and straight lanes and real chains; the flowpipe of the law
contains highway-env's own vehicle driven by the concrete law at the environments' frequencies;
the remainder's terms are needed; and the flowpipes' usefulness is measured and printed."""

from __future__ import annotations

import dataclasses
import itertools
import math
import time
import warnings

import numpy as np
import pytest

import rta.backup_lane as backup_lane
from reach import BicycleParams, Interval, Zonotope, reach_bicycle
from reach.occupancy import ego_occupancy
from rta.backup_lane import BrakeAlongLane
from rta.certify import RECOVERY_ORDER
from rta.controllers.base import ActuatorLimits
from rta.road_network import NetworkRoad
from rta.world import VehicleState, WorldState

gym = pytest.importorskip("gymnasium")
pytest.importorskip("highway_env")
from highway_env.road.lane import CircularLane, SineLane, StraightLane  # noqa: E402
from highway_env.vehicle.kinematics import Vehicle  # noqa: E402

PARAMS = BicycleParams.table2(min_speed_mps=0.0, max_speed_mps=20.0)  # the Certifier's ego
LIMITS = ActuatorLimits(PARAMS.accel_min_mps2, PARAMS.accel_max_mps2, PARAMS.steering_max_rad)
#: (policy period, simulation sub-steps): roundabout / merge (15 Hz, 1 Hz), racetrack (15 Hz,
#: 5 Hz), the project's (10 Hz, 2 Hz)
TIMINGS = {"roundabout": (1.0, 15), "racetrack": (0.2, 3), "merge": (1.0, 15), "project": (0.5, 5)}


def _road(name: str) -> NetworkRoad:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        env = gym.make(name)
        env.reset(seed=0)
    road = NetworkRoad.from_env(env)
    env.close()
    return road


@pytest.fixture(scope="module")
def roads() -> dict[str, NetworkRoad]:
    return {k: _road(f"{k}-v0") for k in ("roundabout", "racetrack", "merge")}


def _synthetic_lanes(rng: np.random.Generator) -> list[object]:
    out: list[object] = []
    for R in (10.0, 14.0, 25.0, 60.0, 200.0):
        for cw in (True, False):
            ph = rng.uniform(-math.pi, math.pi)
            span = rng.uniform(0.5, 3.3) * (1 if cw else -1)
            out.append(CircularLane(rng.normal(size=2) * 50, R, ph, ph + span, clockwise=cw))
    for A, om in ((3.25, 0.0393), (5.0, 0.0739), (2.0, 0.2), (-3.0, 0.1)):
        h = rng.uniform(-math.pi, math.pi)
        st = rng.normal(size=2) * 50
        out.append(SineLane(st, st + 80 * np.array([math.cos(h), math.sin(h)]), A, om, rng.uniform(-3, 3)))
    for h in (0.0, 2.0, -2.7):
        st = rng.normal(size=2) * 50
        out.append(StraightLane(st, st + 100 * np.array([math.cos(h), math.sin(h)])))
    return out


def _random_set(lane: object, rng: np.random.Generator) -> Zonotope:
    """A zonotope near the lane: centre at a random progress and offset, heading the lane's plus
    an error and whole turns, speed 0-25 m/s; 2-6 random generators."""
    s = rng.uniform(-5.0, lane.length + 5.0)
    r = rng.uniform(-3.0, 3.0)
    p = lane.position(s, r)
    psi = lane.heading_at(s) + rng.uniform(-0.4, 0.4) + 2 * math.pi * rng.integers(-2, 3)
    v = rng.uniform(0.0, 25.0)
    k = int(rng.integers(2, 7))
    scale = np.array([rng.uniform(0.0, 1.5), rng.uniform(0.0, 1.5), rng.uniform(0.0, 0.12), rng.uniform(0.0, 2.0)])
    G = rng.normal(size=(4, k)) * scale[:, None] / math.sqrt(k)
    c = np.array([p[0], p[1], psi, max(v, float(np.abs(G[3]).sum()) - 0.5)])  # speeds from -0.5 m/s
    return Zonotope(c, G)


def _factors(p: int, n: int, rng: np.random.Generator) -> np.ndarray:
    """Every vertex of the factor box (p <= 7), then random factors (half on the box's faces)."""
    verts = np.array(list(itertools.product((-1.0, 1.0), repeat=p)))
    rand = rng.uniform(-1, 1, size=(max(n - len(verts), 0), p))
    face = rng.random(len(rand)) < 0.5
    rand[face, rng.integers(p, size=int(face.sum()))] = rng.choice([-1.0, 1.0], size=int(face.sum()))
    return np.vstack([verts, rand])


def _outside(bk: BrakeAlongLane, S: Zonotope, n: int, rng: np.random.Generator) -> tuple[int, int]:
    """(samples, samples whose concrete command is outside the correlated input set)."""
    U = bk.input_set(S)
    c, G = S.center, S.generators
    p = G.shape[1]
    cu, Gu = U.set.center, U.set.generators
    own = Zonotope(np.zeros(2), Gu[:, p:]) if Gu.shape[1] > p else Zonotope(np.zeros(2), np.zeros((2, 0)))
    A = _factors(p, n, rng)
    X = c + A @ G.T
    cmds = np.array([bk.command_at(*x) for x in X])
    resid = cmds - (cu + A @ Gu[:, :p].T)
    return len(X), int((~own.contains_points(resid, tol=0.0)).sum())


def _input_set_check(rng: np.random.Generator, n_sets: int, per_set: int) -> tuple[int, int, int]:
    total = bad = fallback = 0
    lanes = _synthetic_lanes(rng)
    for i in range(n_sets):
        lane = lanes[i % len(lanes)]
        T = (1.0, 0.5, 0.2)[i % 3]
        bk = BrakeAlongLane((lane,), period_s=T, limits=LIMITS)
        S = _random_set(lane, rng)
        fallback += int(not math.isfinite(bk.steering_set(S)[2]))
        n, b = _outside(bk, S, per_set, rng)
        total, bad = total + n, bad + b
    return total, bad, fallback


def test_input_set_contains_every_concrete_command() -> None:
    rng = np.random.default_rng(0)
    total, bad, fallback = _input_set_check(rng, 150, 40)
    print(f"\ninput_set: {total} sampled states over 150 sets, {bad} outside, {fallback} sets unbounded")
    assert total >= 2000 and bad == 0
    assert fallback <= 15  # the whole steering range only where a piece cannot be bounded


def test_input_set_on_chains_across_lane_ends(roads) -> None:
    """Sets straddling a lane's end on real chains: the roundabout's ring (arc to arc), its exit
    (arc to sine), the racetrack (arc to straight, and its 181 deg arc), the merge (sine to
    straight)."""
    rng = np.random.default_rng(1)
    total = bad = 0
    starts = [("roundabout", ("se", "ex", 0)), ("roundabout", ("ex", "exs", 0)), ("racetrack", ("d", "e", 0)),
              ("racetrack", ("b", "c", 1)), ("merge", ("k", "b", 0)), ("roundabout", ("sx", "se", 1))]
    for name, lid in starts:
        bk = BrakeAlongLane.along(roads[name], lid, 60.0, period_s=TIMINGS[name][0], limits=LIMITS)
        ln = bk.lanes[0]
        for _ in range(12):
            s = ln.length_m + rng.uniform(-2.0, 2.0)
            p = ln.position(s, rng.uniform(-2, 2))
            c = [p[0], p[1], ln.heading_at(s) + rng.uniform(-0.2, 0.2), rng.uniform(1, 20)]
            S = Zonotope(c, rng.normal(size=(4, 4)) * np.array([0.8, 0.8, 0.05, 1.0])[:, None])
            n, b = _outside(bk, S, 40, rng)
            total, bad = total + n, bad + b
    print(f"\nchains: {total} sampled states, {bad} outside")
    assert total >= 2000 and bad == 0


def test_command_is_the_world_law() -> None:
    lane = CircularLane([0, 0], 20.0, 0.0, math.pi, clockwise=False)
    bk = BrakeAlongLane((lane,), limits=LIMITS)
    p = lane.position(5.0, 0.5)
    world = WorldState(VehicleState(p[0], p[1], lane.heading_at(5.0) + 4 * math.pi, 12.0))
    assert bk.command(world) == bk.command_at(p[0], p[1], lane.heading_at(5.0), 12.0)
    assert bk.command(world)[0] == -5.0 and abs(bk.command(world)[1]) <= LIMITS.steering_max_rad


# ---------------------------------------------------------------------------------- flowpipes

def _stop_periods(bk: BrakeAlongLane, v_max: float) -> int:
    return int(math.ceil(max(v_max, 0.0) / (bk.brake_mps2 * bk.period_s) + 1e-9)) + 1


def _flowpipe(bk: BrakeAlongLane, S0: Zonotope, substeps: int):
    n = _stop_periods(bk, float(S0.interval_hull().upper[3]))
    return reach_bicycle(S0, lambda k, S: bk.input_set(S), n, policy_period_s=bk.period_s, substeps=substeps,
                         params=PARAMS, order=RECOVERY_ORDER)


def _drive(bk: BrakeAlongLane, x0: np.ndarray, periods: int, substeps: int) -> np.ndarray:
    """highway-env's own Vehicle (no road) under the concrete law: the state at every sub-step."""
    veh = Vehicle(None, [float(x0[0]), float(x0[1])], float(x0[2]), float(x0[3]))
    veh.LENGTH = PARAMS.length_m
    veh.MIN_SPEED, veh.MAX_SPEED = PARAMS.min_speed_mps, PARAMS.max_speed_mps
    out = [np.array(x0, float)]
    for _ in range(periods):
        a, d = bk.command_at(veh.position[0], veh.position[1], veh.heading, veh.speed)
        veh.act({"acceleration": a, "steering": float(np.clip(d, -PARAMS.steering_max_rad, PARAMS.steering_max_rad))})
        for _ in range(substeps):
            veh.step(bk.period_s / substeps)
            out.append(np.array([veh.position[0], veh.position[1], veh.heading, veh.speed]))
    return np.array(out)


def _start_set(lane, s: float, r: float, de: float, v: float, half: tuple[float, ...]) -> Interval:
    p = lane.position(s, r)
    c = np.array([p[0], p[1], lane.heading_at(s) + de, v])
    return Interval(c - np.array(half), c + np.array(half))


FLOW_CASES = [  # (road, lane, timing, progress, offset, heading error, speed)
    ("roundabout", ("se", "ex", 0), "roundabout", 3.0, 0.3, 0.03, 12.0),
    ("roundabout", ("sx", "se", 1), "project", 6.0, -0.5, -0.05, 18.0),
    ("racetrack", ("d", "e", 0), "racetrack", 10.0, 0.0, 0.02, 15.0),
    ("racetrack", ("d", "e", 0), "project", 30.0, 0.5, -0.04, 20.0),
    ("merge", ("k", "b", 0), "merge", 20.0, 0.3, 0.02, 16.0),
]


@pytest.mark.parametrize("case", FLOW_CASES, ids=lambda c: f"{c[0]}-{c[1][0]}{c[1][1]}-{c[2]}")
def test_flowpipe_contains_highway_envs_vehicle(roads, case) -> None:
    name, lid, timing, s, r, de, v = case
    T, sub = TIMINGS[timing]
    bk = BrakeAlongLane.along(roads[name], lid, 80.0, period_s=T, limits=LIMITS)
    S0 = _start_set(bk.lanes[0], s, r, de, v, (0.25, 0.25, 0.01, 0.3))
    fp = _flowpipe(bk, S0, sub)
    rng = np.random.default_rng(3)
    X0 = np.vstack([S0.vertices(), rng.uniform(S0.lower, S0.upper, size=(24, 4))])
    periods = (len(fp.step_sets) - 1) // sub
    trajs = np.array([_drive(bk, x0, periods, sub) for x0 in X0])
    bad = sum(int((~Z.contains_points(trajs[:, j], tol=1e-9)).sum()) for j, Z in enumerate(fp.step_sets))
    n = trajs.shape[0] * trajs.shape[1]
    print(f"\n{name} {lid} T={T}: {trajs.shape[0]} runs x {trajs.shape[1]} steps = {n} states, {bad} outside")
    assert bad == 0
    assert float(fp.final_set.interval_hull().upper[3]) <= 1e-3  # it stands


# ---------------------------------------------------------------------------------- the terms

def test_the_remainder_terms_are_needed(monkeypatch) -> None:
    """Dropping the curvature's partials (the look-ahead on a sine lane) or the spread of the
    lateral gain (its speed derivative) makes the input-set check fail."""
    rng = np.random.default_rng(0)
    assert _input_set_check(rng, 60, 40)[1] == 0
    real = backup_lane.BrakeAlongLane._grad

    def no_kappa(self, fb, e, v):
        zero = (0.0, 0.0)
        return real(self, dataclasses.replace(fb, k_x=zero, k_y=zero, k_v=zero), e, v)

    monkeypatch.setattr(backup_lane.BrakeAlongLane, "_grad", no_kappa)
    assert _input_set_check(np.random.default_rng(0), 60, 40)[1] > 0
    monkeypatch.undo()

    def point_gains(self, fb, e, v):
        m = 0.5 * (v[0] + v[1])
        return real(self, fb, e, (m, m))

    monkeypatch.setattr(backup_lane.BrakeAlongLane, "_grad", point_gains)
    assert _input_set_check(np.random.default_rng(0), 60, 40)[1] > 0


# ---------------------------------------------------------------------------------- usefulness

USE_CASES = [("roundabout ring R=20", "roundabout", ("se", "ex", 0), "roundabout", 6.0),
             ("racetrack R=15", "racetrack", ("d", "e", 0), "racetrack", 6.0),
             ("merge sine", "merge", ("k", "b", 0), "merge", 6.0)]


def test_usefulness_is_measured(roads) -> None:
    """Printed, not asserted beyond standing: from 5/10/15/20 m/s with a small start set, the
    stop distance, the widest lateral extent of the step sets, whether every step set's
    footprint stays in the lane chain's inner polygon and in the road's drivable_inner, and the
    compute time (after one warm-up flowpipe). The lanes' inner polygons are each shrunk by
    1e-6 m, so their union has slivers at the joints: the areas are closed by 1e-5 m first."""
    import shapely
    from shapely.ops import unary_union

    rows = []
    for label, name, lid, timing, s in USE_CASES:
        T, sub = TIMINGS[timing]
        bk = BrakeAlongLane.along(roads[name], lid, 80.0, period_s=T, limits=LIMITS)
        chain = unary_union([ln.inner for ln in bk.lanes]).buffer(1e-5).buffer(-1e-5)
        area = roads[name].drivable_inner.buffer(1e-5).buffer(-1e-5)
        _flowpipe(bk, _start_set(bk.lanes[0], s, 0.0, 0.0, 10.0, (0.1, 0.1, 0.005, 0.1)), sub)
        for v in (5.0, 10.0, 15.0, 20.0):
            S0 = _start_set(bk.lanes[0], s, 0.0, 0.0, v, (0.1, 0.1, 0.005, 0.1))
            t0 = time.perf_counter()
            fp = _flowpipe(bk, S0, sub)
            ms = 1e3 * (time.perf_counter() - t0)
            assert float(fp.final_set.interval_hull().upper[3]) <= 1e-3
            lat, in_chain, in_area = 0.0, True, True
            for Z in fp.step_sets:
                h = Z.interval_hull()
                hw = bk._frames[bk.lane_index(*Z.center[:2])]  # noqa: SLF001 (the chosen lane)
                fb = hw.box(h.lower, h.upper, (0.0, 0.0), 0.0)
                if fb is not None:
                    lat = max(lat, abs(fb.r[0]), abs(fb.r[1]))
                poly = shapely.Polygon(ego_occupancy(Z, PARAMS.length_m, PARAMS.width_m).polygon_vertices())
                in_chain = in_chain and chain.contains(poly)
                in_area = in_area and area.contains(poly)
            dist = sum(float(np.hypot(*(b.center[:2] - a.center[:2]))) for a, b in zip(fp.step_sets, fp.step_sets[1:]))
            rows.append((label, v, dist, lat, in_chain, in_area, ms))
    print("\n| lane | v0 m/s | stop distance m | widest |r| m | footprint in chain inner | in drivable_inner | ms |")
    print("| --- | --- | --- | --- | --- | --- | --- |")
    for label, v, dist, lat, a, b, ms in rows:
        print(f"| {label} | {v:.0f} | {dist:.1f} | {lat:.2f} | {a} | {b} | {ms:.0f} |")


def test_the_certifier_runs_it(roads) -> None:
    """The Certifier reads the backup's brake_mps2, period_s and input_set: its recovery flowpipe
    from a set (no first command) is the law's flowpipe above, and ends standing."""
    from rta.certify import Certifier

    T, sub = TIMINGS["roundabout"]
    bk = BrakeAlongLane.along(roads["roundabout"], ("se", "ex", 0), 80.0, period_s=T, limits=LIMITS)
    S0 = _start_set(bk.lanes[0], 6.0, 0.0, 0.0, 12.0, (0.1, 0.1, 0.005, 0.1))
    cert = Certifier(backup=bk, substeps=sub)
    fp = cert.recovery_flowpipe_from(S0, None)
    ref = _flowpipe(bk, S0, sub)
    assert cert.stopped(fp) and len(fp.step_sets) == len(ref.step_sets)
    for a, b in zip(fp.step_sets, ref.step_sets):
        assert np.array_equal(a.center, b.center) and np.array_equal(a.generators, b.generators)
