"""The Python wrappers around the compiled prediction, and the world set, made cheaper with the
same results to the bit: each new path against the code it replaced (kept here as the
reference) on the arguments of real decisions (captured from short episodes) and on edge
cases.

* ``PredictionContext.prefix``: ``np.allclose(a, b, rtol=0, atol=1e-9)`` by ``_close``, a
  prefix served again while its grid is the memoised one, built without ``dataclasses.replace``;
* ``_predict_others_compiled``: the per-vehicle headings, the kernel's arrays and the stable
  sorts at once;
* ``_other_vehicles_reach_bounds_compiled``: the input checks by a few array tests, the
  steering keys' rounded headings at once;
* ``WorldSet.around``: every box a row of one block; ``Interval``'s generators built on first
  read, its radius ``0.5 * (hi - lo)``.
"""

from __future__ import annotations

import copy
import dataclasses
import math
import pickle

import numpy as np
import pytest

from reach import occupancy as occ
from reach.errors import InvalidInputError, NonFiniteError, ShapeError
from reach.sets.zonotope import Interval, Zonotope
from reach.solve import kernels
from reach.solve import predict_kernels as pk

_FIELDS = ("times_s", "centre_lo", "centre_hi", "occ_lo", "occ_hi", "speed_lo", "speed_hi")


def _same(a, b) -> bool:
    """Equal to the bit: shape, dtype, values, NaN where NaN, signed zeros."""
    a, b = np.asarray(a), np.asarray(b)
    return a.shape == b.shape and a.dtype == b.dtype and np.array_equal(a, b, equal_nan=True) and \
        np.array_equal(np.signbit(a), np.signbit(b))


def _same_prediction(r, c) -> bool:
    types = [tuple(map(type, b)) for b in r.bands] == [tuple(map(type, b)) for b in c.bands]
    return all(_same(getattr(r, f), getattr(c, f)) for f in _FIELDS) and r.bands == c.bands and types and \
        r.changing == c.changing and r.bounds == c.bounds


@pytest.fixture(scope="module", autouse=True)
def _compiled():
    if not kernels.AVAILABLE:
        yield
        return
    kernels.warm_up()
    pk.warm_up()
    was = kernels.enabled()
    kernels.set_enabled(True)
    yield
    kernels.set_enabled(was)


# ----------------------------------------------------------------------------- the old code


def _old_prefix(ctx, times, blind, front):
    """``PredictionContext.prefix`` as it was (``np.allclose``, ``dataclasses.replace``), on
    its own memo ``ctx._old_grids``."""
    from rta.spec.prediction import prediction_grid, predict_others

    grids = ctx.__dict__.setdefault("_old_grids", {})
    ws, A = ctx.world_set, ctx.assumptions
    if times.shape[0] < 2:
        return predict_others(ws, ctx.road, A, times, blind_lanes=blind, blind_mask=front)
    dt = float(times[1] - times[0])
    key = (blind, round(dt, 12), float(times[0]))
    p = grids.get(key)
    if p is None or p.times_s.shape[0] < times.shape[0] or \
            not np.allclose(p.times_s[: times.shape[0]], times, rtol=0, atol=1e-9):
        grid = prediction_grid(dt, max(ctx.grid_substeps, times.shape[0]), float(times[0]))
        if not np.allclose(grid[: times.shape[0]], times, rtol=0, atol=1e-9):
            return predict_others(ws, ctx.road, A, times, blind_lanes=blind, blind_mask=front)
        p = predict_others(ws, ctx.road, A, grid, blind_lanes=blind, blind_mask=front)
        grids[key] = p
    T = times.shape[0]
    return dataclasses.replace(p, times_s=p.times_s[:T], centre_lo=p.centre_lo[:, :T], centre_hi=p.centre_hi[:, :T],
                               occ_lo=p.occ_lo[:, :T], occ_hi=p.occ_hi[:, :T], speed_lo=p.speed_lo[:, :T],
                               speed_hi=p.speed_hi[:, :T])


def _old_predict_others_compiled(world_set, road, assumptions, times_s, *, blind_lanes=frozenset(),
                                 blind_mask=None):
    """``_predict_others_compiled`` as it was (a loop over the vehicles)."""
    from rta.spec import prediction as P

    road = P._road(road)
    A = assumptions
    world = world_set.nominal
    others = world.others
    t = np.asarray(times_s, dtype=float).reshape(-1)
    n, T = len(others), t.shape[0]
    if n == 0:
        return P._predict_others_reference(world_set, road, A, times_s, blind_lanes=blind_lanes, blind_mask=blind_mask)
    pe = max(world_set.position_error_m, A.position_error_m)
    se = max(world_set.speed_error_mps, A.speed_error_mps)
    lw = road.lane_width_m
    bands, changing, bnds = [], [], []
    states = np.empty((n, 4))
    for i, o in enumerate(others):
        blind = blind_lanes if (blind_mask is None or bool(blind_mask[i])) else frozenset()
        band, ch = P.y_band(road, o, A, blind)
        b = A.bounds_for(band, ch, o.length_m, o.width_m, crashed=o.crashed, lane_width_m=lw)
        heading = o.heading_rad if o.crashed else min(max(o.heading_rad, -b.heading_max_rad), b.heading_max_rad)
        states[i] = (o.x_m, o.y_m, heading, o.speed_mps)
        bands.append(band)
        changing.append(ch)
        bnds.append(b)
    c_lo, c_hi = _old_reach_compiled(states, bnds, t, position_error_m=pe, speed_error_mps=se)
    xs = [o.x_m for o in others]
    V = np.array((xs, [bd[0] for bd in bands], [bd[1] for bd in bands], [o.width_m for o in others],
                  [o.length_m for o in others], [o.speed_mps for o in others], [o.heading_rad for o in others],
                  [b.heading_max_rad for b in bnds]), dtype=np.float64)
    Q = np.array((float(world_set.ego_set.lower[0]) - A.chain_gap_max_m, world.ego.x_m, A.chain_gap_max_m,
                  A.impact_push_s, A.reverse_speed_max_mps, A.accel_min_mps2, A.accel_max_mps2, A.speed_min_mps,
                  A.speed_max_mps, se), dtype=np.float64)
    front = np.array(sorted(range(n), key=lambda k: -xs[k]), dtype=np.int64)
    back = np.array(sorted(range(n), key=lambda k: xs[k]), dtype=np.int64)
    v_lo, v_hi = np.empty((n, T)), np.empty((n, T))
    o_lo, o_hi = np.empty((n, T, 2)), np.empty((n, T, 2))
    pk.chain(front, back, V, np.array([o.crashed for o in others], dtype=np.bool_), np.array(t, dtype=np.float64),
             c_lo, c_hi, Q, v_lo, v_hi, o_lo, o_hi, np.zeros(n, dtype=np.bool_))
    return P.OthersPrediction(times_s=t, centre_lo=c_lo, centre_hi=c_hi, occ_lo=o_lo, occ_hi=o_hi, speed_lo=v_lo,
                              speed_hi=v_hi, bands=tuple(bands), changing=tuple(changing), bounds=tuple(bnds))


def _old_reach_compiled(states, bounds, times_s, *, position_error_m=0.0, speed_error_mps=0.0):
    """``_other_vehicles_reach_bounds_compiled`` as it was (``_many_inputs``, a key per vehicle)."""
    S, t, pe, ve = occ._many_inputs(states, bounds, times_s, position_error_m, speed_error_mps)
    S = np.array(S, dtype=np.float64, order="C")
    t = np.array(t, dtype=np.float64)
    n, T = S.shape[0], t.shape[0]
    lower, upper = np.empty((n, T, 2)), np.empty((n, T, 2))
    live, rows, gidx = [], [], []
    bank = occ._TABLES
    bank.reserve(n)
    for i, b in enumerate(bounds):
        if b.crashed:
            lower[i], upper[i] = occ.other_vehicle_reach_bounds(S[i], b, t, position_error_m=pe, speed_error_mps=ve)
            continue
        live.append(i)
        rows.append(b._kernel_row)
        if b.slip_max_rad > 0.0 and T:
            psi = abs(float(S[i, 2]))
            gidx.append(bank.row(occ._direction_key(b, occ._np_h(b.heading_max_rad, psi), psi)))
        else:
            gidx.append(0)
    if not live:
        return lower, upper
    pk.reach_live(S, np.array(live, dtype=np.int64), np.array(rows, dtype=np.float64), bank.cos, bank.theta0,
                  np.array(gidx, dtype=np.int64), t, pe, ve, occ._SPEED_GRID, lower, upper)
    return lower, upper


def _old_box(lo, hi):
    """``Interval._set`` as it was: the generators ``np.diag(0.5 * (hi - lo))`` at once."""
    lo, hi = np.array(lo, dtype=np.float64), np.array(hi, dtype=np.float64)
    return lo, hi, 0.5 * (lo + hi), np.diag(0.5 * (hi - lo))


def _old_around(world, position_m=0.0, heading_rad=0.0, speed_mps=0.0):
    r = np.array([position_m, position_m, heading_rad, speed_mps], dtype=np.float64)
    boxes = [_old_box(v.state - r, v.state + r) for v in (world.ego, *world.others)]
    rad = [np.diag(G).copy() for *_, G in boxes[1:]]
    pe = float(max(max(q[0], q[1]) for q in rad)) if rad else 0.0
    se = float(max(q[3] for q in rad)) if rad else 0.0
    return boxes, pe, se


# ----------------------------------------------------------------------------- captured decisions


@pytest.fixture(scope="module")
def captured():
    """The arguments of the wrappers over two short episodes (seeded)."""
    import rta.spec.prediction as prediction
    import rta.world as world_mod
    from rta import closed_loop
    from rta.controllers import ActuatorLimits
    from rta.evaluation import make_controller
    from rta.highway import make_env

    rec: dict[str, list] = {"prefix": [], "predict": [], "reach": [], "around": []}
    o_prefix, o_pred = prediction.PredictionContext.prefix, prediction._predict_others_compiled
    o_reach, o_around = occ._other_vehicles_reach_bounds_compiled, world_mod.WorldSet.around.__func__

    def prefix(self, times, blind, front):
        rec["prefix"].append((self, np.array(times), blind, np.array(front)))
        return o_prefix(self, times, blind, front)

    def pred(*a, **k):
        rec["predict"].append((a, k))
        return o_pred(*a, **k)

    def reach(*a, **k):
        rec["reach"].append((a, k))
        return o_reach(*a, **k)

    def around(cls, world, **k):
        rec["around"].append((world, k))
        return o_around(cls, world, **k)

    mp = pytest.MonkeyPatch()
    mp.setattr(prediction.PredictionContext, "prefix", prefix)
    mp.setattr(prediction, "_predict_others_compiled", pred)
    mp.setattr(occ, "_other_vehicles_reach_bounds_compiled", reach)
    mp.setattr(world_mod.WorldSet, "around", classmethod(around))
    try:
        for seed, steps in ((0, 14), (3, 10)):
            ctrl = make_controller("simplex/ppo-shield", 1, "switch")
            ctrl.reset()
            env = make_env(1.5, seed=seed)
            for _ in closed_loop.run(env, closed_loop.policy(ctrl), steps, limits=ActuatorLimits()):
                pass
    finally:
        mp.undo()
    assert all(rec.values())
    return rec


def test_captured_prefixes_as_before(captured):
    """Every captured decision's prefix calls, replayed in order on a fresh context, give the old
    prefix's arrays (and the memo serves the repeated ones)."""
    from rta.spec.prediction import PredictionContext

    by_ctx: dict[int, tuple] = {}
    for ctx, times, blind, front in captured["prefix"]:
        by_ctx.setdefault(id(ctx), (ctx, []))[1].append((times, blind, front))
    n = 0
    for ctx, calls in by_ctx.values():
        new = PredictionContext(ctx.world_set, ctx.road, ctx.assumptions)
        old = PredictionContext(ctx.world_set, ctx.road, ctx.assumptions)
        for times, blind, front in calls + calls[:1]:
            assert _same_prediction(_old_prefix(old, times, blind, front), new.prefix(times, blind, front))
            n += 1
    assert n >= len(captured["prefix"])


def test_captured_predictions_as_before(captured):
    n = 0
    for a, k in captured["predict"]:
        assert _same_prediction(_old_predict_others_compiled(*a, **k), occ_pred()(*a, **k))
        n += 1
    assert n


def occ_pred():
    from rta.spec import prediction

    return prediction._predict_others_compiled


def test_captured_predictions_varied_as_before(captured):
    """The captured worlds with crashed vehicles, errors, blind lanes and masks, and states
    given as numpy floats (the per-vehicle band path)."""
    f = occ_pred()
    for j, (a, k) in enumerate(captured["predict"][::3]):
        ws, road, A, times = a[:4]
        others = tuple(dataclasses.replace(o, crashed=(i % 4 == 1), y_m=np.float64(o.y_m) if j % 2 else o.y_m)
                       for i, o in enumerate(ws.nominal.others))
        ws2 = dataclasses.replace(ws, nominal=dataclasses.replace(ws.nominal, others=others))
        A2 = dataclasses.replace(A, speed_error_mps=0.4, position_error_m=0.3)
        mask = np.arange(len(others)) % 2 == 0
        for kw in (dict(k, blind_lanes=frozenset({1, 2})), dict(blind_lanes=frozenset({0, 3}), blind_mask=mask)):
            assert _same_prediction(_old_predict_others_compiled(ws2, road, A2, times, **kw),
                                    f(ws2, road, A2, times, **kw))


def test_captured_reach_bounds_as_before(captured):
    for a, k in captured["reach"]:
        old = _old_reach_compiled(*a, **k)
        new = occ._other_vehicles_reach_bounds_compiled(*a, **k)
        assert all(_same(x, y) for x, y in zip(old, new, strict=True))


def test_captured_world_sets_as_before(captured):
    from rta.world import WorldSet

    for world, k in captured["around"] + [(w, {"position_m": 0.3, "heading_rad": 0.01, "speed_mps": 0.7})
                                          for w, _ in captured["around"][::5]]:
        ws = WorldSet.around(world, **k)
        boxes, pe, se = _old_around(world, **k)
        got = (ws.ego_set, *ws.other_sets)
        assert len(got) == len(boxes)
        for box, (lo, hi, c, G) in zip(got, boxes, strict=True):
            assert type(box) is Interval
            assert _same(box.lower, lo) and _same(box.upper, hi) and _same(box.center, c)
            assert _same(box.radius, np.diag(G)) and _same(box.generators, G) and _same(box._G, G)
        assert ws.position_error_m == pe and ws.speed_error_mps == se
        assert type(ws.position_error_m) is float and type(ws.speed_error_mps) is float
        # the errors as the properties compute them from the boxes
        again = WorldSet(ws.nominal, ws.ego_set, ws.other_sets)
        assert again.position_error_m == pe and again.speed_error_mps == se


# ----------------------------------------------------------------------------- edge cases


def test_close_is_allclose():
    from rta.spec.prediction import _close

    rng = np.random.default_rng(3)
    vals = [0.0, -0.0, 1e-9, -1e-9, 2e-9, 1.0, 1.0 + 1e-9, 1.0 + 2e-9, 70.0, math.inf, -math.inf, math.nan, 5e-10]
    for _ in range(3000):
        n = int(rng.integers(1, 4))
        a = np.array(rng.choice(vals, n), dtype=np.float64)
        b = np.array(rng.choice(vals, n), dtype=np.float64)
        if rng.random() < 0.5:
            b = a + rng.choice([0.0, 1e-9, -1e-9, 1e-10, 3e-9], n)
        with np.errstate(invalid="ignore"):
            assert _close(a, b) == bool(np.allclose(a, b, rtol=0, atol=1e-9)), (a, b)


def test_steering_headings_as_direction_key():
    rng = np.random.default_rng(5)
    psi = np.concatenate([[0.0, -0.0, 0.01, -0.01, 0.02, 0.03, 1e-14, math.pi / 2, -math.pi / 2, 1.5707, 3.0, 1e6],
                          rng.uniform(-1.6, 1.6, 500), np.round(rng.uniform(-1.6, 1.6, 200), 2)])
    b = occ.OtherVehicleBounds(slip_max_rad=0.3, heading_from_steering=True)
    got = occ._steering_headings(psi)
    for p, h in zip(psi.tolist(), got, strict=True):
        want = occ._direction_key(b, 0.0, abs(p))
        key = (h, *b._steering_key)
        assert key == want and math.copysign(1.0, h) == math.copysign(1.0, want[0])
        assert type(h) is float
    assert occ._steering_headings(np.array([0.1, math.nan])) is None


def test_reach_inputs_checked_as_before():
    """The fast check passes exactly what the old checks pass, and anything else raises the
    old errors."""
    b = occ.OtherVehicleBounds(slip_max_rad=0.3, heading_from_steering=True)
    S = np.array([[0.0, 0.0, 0.1, 20.0]])
    good = np.array([0.0, 0.1, 0.2])
    cases = [(S, good, 0.0, 0.0), (S, np.array([0.1, 0.0]), 0.0, 0.0), (S, np.array([-0.1, 0.0]), 0.0, 0.0),
             (S, np.array([0.0, math.nan]), 0.0, 0.0), (S, np.array([0.0, math.inf]), 0.0, 0.0),
             (S, good, -0.1, 0.0), (S, good, 0.0, math.nan), (S, good, math.inf, 0.0), (S, good, 0, 0.0),
             (S, good, np.float64(0.2), 0.0), (S.reshape(-1), good, 0.0, 0.0), (np.vstack([S, S]), good, 0.0, 0.0),
             (S.astype(np.float32), good, 0.0, 0.0), (S, [0.0, 0.1], 0.0, 0.0), (S, np.array([], dtype=float), 0.0, 0.0),
             (S, np.array([1e308, 1e308]), 0.0, 0.0)]
    for Sx, t, pe, ve in cases:
        try:
            want = _old_reach_compiled(Sx, [b], t, position_error_m=pe, speed_error_mps=ve)
        except (InvalidInputError, ShapeError, NonFiniteError, ValueError) as e:
            with pytest.raises(type(e)):
                occ._other_vehicles_reach_bounds_compiled(Sx, [b], t, position_error_m=pe, speed_error_mps=ve)
            continue
        got = occ._other_vehicles_reach_bounds_compiled(Sx, [b], t, position_error_m=pe, speed_error_mps=ve)
        assert all(_same(x, y) for x, y in zip(want, got, strict=True))


def test_interval_generators_lazy_and_equal():
    rng = np.random.default_rng(11)
    for _ in range(200):
        n = int(rng.integers(1, 6))
        lo = rng.normal(0, 10, n) * rng.choice([1.0, 1e-300, 1e300], n)
        hi = lo + np.abs(rng.normal(0, 3, n)) * rng.choice([0.0, 1.0, 1e-320], n)
        for box in (Interval(lo, hi), Interval._trusted_bounds(lo, hi), *Interval._from_rows(lo[None], hi[None])):
            _, _, c, G = _old_box(lo, hi)
            assert _same(box.radius, np.diag(G)) and _same(box.center, c)
            assert _same(box.generators, G) and box.generators is box._G and not box.generators.flags.writeable
            assert box.num_generators == n and _same(box.radius_vector(), np.abs(G).sum(axis=1))
            r = box.radius
            r[0] = 1.0  # a fresh array, as np.diag(G).copy() was
            assert _same(box.radius, np.diag(G))
    box = Interval([0.0, 1.0], [2.0, 4.0])
    for other in (pickle.loads(pickle.dumps(box)), copy.deepcopy(box), copy.copy(box)):
        assert _same(other.lower, box.lower) and _same(other.generators, box.generators)
    z = box.linear_map(np.eye(2)).minkowski_sum(box)
    assert isinstance(z, Zonotope) and z.num_generators == 4
    with pytest.raises(AttributeError):
        box.no_such_attribute  # noqa: B018


def test_from_rows_boxes_are_read_only_and_independent_of_the_inputs():
    lo, hi = np.zeros((3, 4)), np.ones((3, 4))
    boxes = Interval._from_rows(lo, hi)
    lo[:] = 5.0
    for box in boxes:
        assert _same(box.lower, np.zeros(4)) and _same(box.upper, np.ones(4))
        for a in (box.lower, box.upper, box.center, box.generators):
            assert not a.flags.writeable


def test_random_world_sets_as_before():
    """Random worlds (positions far apart in size, so the boxes' radii differ in their last
    bits between x and y) and errors, none and one other vehicle included."""
    from rta.world import VehicleState, WorldSet, WorldState

    rng = np.random.default_rng(17)
    for j in range(300):
        n = int(rng.integers(0, 6))
        vs = [VehicleState(float(rng.uniform(-1e4, 1e4)), float(rng.uniform(-2, 14) * rng.choice([1.0, 1e-3])),
                           float(rng.uniform(-0.5, 0.5)), float(rng.uniform(0, 40))) for _ in range(n + 1)]
        world = WorldState(vs[0], tuple(vs[1:]))
        k = {"position_m": float(rng.choice([0.0, 0.3, 1e-7, rng.uniform(0, 2)])),
             "heading_rad": float(rng.uniform(0, 0.1)), "speed_mps": float(rng.choice([0.0, rng.uniform(0, 2)]))}
        ws = WorldSet.around(world, **k)
        boxes, pe, se = _old_around(world, **k)
        for box, (lo, hi, c, G) in zip((ws.ego_set, *ws.other_sets), boxes, strict=True):
            assert _same(box.lower, lo) and _same(box.upper, hi) and _same(box.center, c) and _same(box._G, G)
        assert ws.position_error_m == pe and ws.speed_error_mps == se, j
