"""The compiled kernels of the others' prediction and the ego's occupancy boxes
(``reach.solve.predict_kernels``) equal their Python references to the bit: on the arguments of
real decisions (captured from short episodes) and on random inputs over the edge cases (zero and
negative speeds, infinite bounds, crashed vehicles, headings beyond pi/2, no times, one time).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from reach import occupancy as occ
from reach.occupancy import OtherVehicleBounds
from reach.sets.zonotope import Interval, Zonotope
from reach.solve import kernels
from reach.solve import predict_kernels as pk

pytestmark = pytest.mark.skipif(not kernels.AVAILABLE, reason="numba is not installed")

_FIELDS = ("times_s", "centre_lo", "centre_hi", "occ_lo", "occ_hi", "speed_lo", "speed_hi")


@pytest.fixture(scope="module", autouse=True)
def _compiled():
    kernels.warm_up()
    assert pk.warm_up(), "the prediction kernels do not compile, or differ from the references (self_check)"
    was = kernels.enabled()
    kernels.set_enabled(True)
    yield
    kernels.set_enabled(was)


def _same(a: np.ndarray, b: np.ndarray) -> bool:
    """Equal to the bit: shapes, values, NaN where NaN, signed zeros."""
    a, b = np.asarray(a), np.asarray(b)
    return a.shape == b.shape and np.array_equal(a, b, equal_nan=True) and np.array_equal(np.signbit(a), np.signbit(b))


def _same_prediction(r, c) -> bool:
    return all(_same(getattr(r, f), getattr(c, f)) for f in _FIELDS) and r.bands == c.bands and \
        r.changing == c.changing and r.bounds == c.bounds


# ----------------------------------------------------------------------------- captured decisions


@pytest.fixture(scope="module")
def captured():
    """The arguments of every call of the three functions in two short episodes (seeded)."""
    import rta.certify as certify
    import rta.spec.prediction as prediction
    import rta.spec.safety as safety
    from rta import closed_loop
    from rta.controllers import ActuatorLimits
    from rta.evaluation import make_controller
    from rta.highway import make_env

    rec: dict[str, list] = {"predict": [], "reach": [], "hulls": []}
    orig = (prediction.predict_others, prediction.other_vehicles_reach_bounds, safety.ego_occupancy_hulls)

    def recorder(name, f):
        def wrapped(*a, **k):
            rec[name].append((a, k))
            return f(*a, **k)
        return wrapped

    mp = pytest.MonkeyPatch()
    po = recorder("predict", orig[0])
    for mod in (prediction, safety, certify):
        mp.setattr(mod, "predict_others", po)
    mp.setattr(prediction, "other_vehicles_reach_bounds", recorder("reach", orig[1]))
    mp.setattr(safety, "ego_occupancy_hulls", recorder("hulls", orig[2]))
    try:
        for seed, steps in ((0, 12), (1, 8)):
            ctrl = make_controller("simplex/ppo-shield", 1, "switch")
            ctrl.reset()
            env = make_env(1.5, seed=seed)
            for _ in closed_loop.run(env, closed_loop.policy(ctrl), steps, limits=ActuatorLimits()):
                pass
    finally:
        mp.undo()
    assert rec["predict"] and rec["reach"] and rec["hulls"]
    return rec


def test_captured_predict_others_bit_identical(captured):
    from rta.spec import prediction

    calls = captured["predict"]
    differ = sum(not _same_prediction(prediction._predict_others_reference(*a, **k),
                                      prediction._predict_others_compiled(*a, **k)) for a, k in calls)
    assert differ == 0, f"{differ} of {len(calls)} captured predictions differ"


def test_captured_reach_bounds_bit_identical(captured):
    calls = captured["reach"]
    differ = 0
    for a, k in calls:
        r = occ._other_vehicles_reach_bounds_reference(*a, **k)
        c = occ._other_vehicles_reach_bounds_compiled(*a, **k)
        differ += not all(_same(x, y) for x, y in zip(r, c))
    assert differ == 0, f"{differ} of {len(calls)} captured reach bounds differ"


def test_captured_hulls_bit_identical(captured):
    calls = captured["hulls"]
    differ = 0
    for a, k in calls:
        r = occ._ego_occupancy_hulls_reference(*a, **k)
        c = occ._ego_occupancy_hulls_compiled(*a, **k)
        differ += not all(_same(x, y) for x, y in zip(r, c))
    assert differ == 0, f"{differ} of {len(calls)} captured hulls differ"


def test_captured_prediction_with_crashed_and_errors(captured):
    """The captured worlds again with some vehicles crashed, measurement errors and a blind lane:
    the chain's crashed branch, the one-vehicle reference inside the kernel's wrapper, v_f != v_s."""
    import dataclasses

    from rta.spec import prediction

    n = 0
    for a, k in captured["predict"][::4]:
        ws, road, A, times = a[:4]
        others = tuple(dataclasses.replace(o, crashed=(i % 3 == 1)) for i, o in enumerate(ws.nominal.others))
        ws2 = dataclasses.replace(ws, nominal=dataclasses.replace(ws.nominal, others=others))
        A2 = dataclasses.replace(A, speed_error_mps=0.4, position_error_m=0.3)
        kw = dict(k, blind_lanes=frozenset({1}))
        r = prediction._predict_others_reference(ws2, road, A2, times, **kw)
        c = prediction._predict_others_compiled(ws2, road, A2, times, **kw)
        assert _same_prediction(r, c)
        n += 1
    assert n


# ----------------------------------------------------------------------------- random inputs

_edge_float = st.sampled_from([0.0, -0.0, 0.5, 3.0, 12.0, 30.0])


@st.composite
def _bounds(draw):
    a_min = draw(st.sampled_from([-math.inf, -6.0, -0.5, 0.0, -0.0]))
    a_max = draw(st.sampled_from([0.0, 0.5, 6.0, math.inf]))
    s_min = draw(st.sampled_from([0.0, 2.0]))
    s_max = s_min + draw(st.sampled_from([0.0, 5.0, 38.0]))
    band = draw(st.one_of(st.none(), st.tuples(st.floats(-2, 6), st.floats(0, 8))))
    return OtherVehicleBounds(
        accel_min_mps2=a_min, accel_max_mps2=a_max, speed_min_mps=s_min, speed_max_mps=s_max,
        heading_max_rad=draw(st.sampled_from([0.0, 0.1, math.pi / 4, 1.5])),
        lateral_speed_max_mps=draw(st.sampled_from([math.inf, 1.5, 0.0])),
        y_min_m=None if band is None else band[0], y_max_m=None if band is None else band[0] + band[1],
        slip_max_rad=draw(st.sampled_from([0.0, 0.05, 0.3, 1.2])),
        lateral_offset_max_m=draw(st.sampled_from([math.inf, 5.25, 0.0])),
        crashed=draw(st.booleans()), impact_push_max_m=draw(st.sampled_from([0.0, 0.7])),
        heading_from_steering=draw(st.booleans()), length_m=draw(st.sampled_from([5.0, 12.0])),
    )


@st.composite
def _times(draw):
    kind = draw(st.sampled_from(["empty", "one", "zero", "grid", "tail", "random"]))
    if kind == "empty":
        return np.zeros(0)
    if kind == "one":
        return np.array([draw(st.sampled_from([0.0, 0.05, 1.0, 70.0]))])
    if kind == "zero":
        return np.zeros(draw(st.integers(1, 3)))
    if kind == "grid":
        return 0.1 * np.arange(draw(st.integers(2, 30)))
    if kind == "tail":
        return np.append(0.1 * np.arange(draw(st.integers(1, 20))), 70.0)
    steps = draw(st.lists(st.floats(0.0, 3.0), min_size=1, max_size=12))
    return np.cumsum(steps)


@st.composite
def _vehicles(draw):
    n = draw(st.integers(0, 6))
    states = np.array([[draw(st.floats(-50, 300)), draw(st.floats(-4, 16)),
                        draw(st.sampled_from([0.0, -0.0, 0.2, -0.7, 1.4, 2.0, -3.0])),
                        draw(st.one_of(_edge_float, st.floats(-3.0, 45.0)))] for _ in range(n)]).reshape(n, 4)
    return states, [draw(_bounds()) for _ in range(n)]


@pytest.mark.filterwarnings("ignore::RuntimeWarning")  # the reference's inf * 0 (infinite accelerations)
@settings(max_examples=250, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(_vehicles(), _times(), st.sampled_from([0.0, 0.3]), st.sampled_from([0.0, 0.4, 2.0]))
def test_random_reach_bounds_bit_identical(vehicles, t, pe, ve):
    S, B = vehicles
    kw = {"position_error_m": pe, "speed_error_mps": ve}
    r = occ._other_vehicles_reach_bounds_reference(S, B, t, **kw)
    c = occ._other_vehicles_reach_bounds_compiled(S, B, t, **kw)
    assert all(_same(x, y) for x, y in zip(r, c))


@st.composite
def _sets(draw):
    out = []
    for _ in range(draw(st.integers(0, 6))):
        d = draw(st.sampled_from([4, 6]))
        p = draw(st.sampled_from([0, 1, 3, 8, 9, 17, 130]))
        rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
        scale = draw(st.sampled_from([0.0, 1e-3, 0.3, 2.0]))
        c = rng.normal(0.0, 5.0, d)
        c[2] = draw(st.sampled_from([0.0, -0.0, 0.3, math.pi / 2, 2.5, -3.1]))
        out.append(Zonotope._trusted(c, rng.normal(0.0, scale, (d, p))))
    return out


@settings(max_examples=150, deadline=None)
@given(_sets(), st.sampled_from([(5.0, 2.0), (4.5, 1.8)]))
def test_random_hulls_bit_identical(sets, fp):
    r = occ._ego_occupancy_hulls_reference(sets, *fp)
    c = occ._ego_occupancy_hulls_compiled(sets, *fp)
    assert all(_same(x, y) for x, y in zip(r, c))


def test_hulls_mixed_dims_intervals_and_fortran_generators():
    """The wrapper's slower gathering (mixed dimensions, Intervals, Fortran-ordered generators)."""
    rng = np.random.default_rng(3)
    sets = [Zonotope._trusted(rng.normal(0, 1, 4), np.asfortranarray(rng.normal(0, 0.2, (4, 9)))),
            Zonotope._trusted(rng.normal(0, 1, 3), rng.normal(0, 0.2, (3, 2))),
            Interval(np.array([0.0, 1.0, -0.2, 3.0]), np.array([1.0, 2.0, 0.1, 4.0]))]
    for group in (sets, sets[:1], [sets[2]]):
        r = occ._ego_occupancy_hulls_reference(group)
        c = occ._ego_occupancy_hulls_compiled(group)
        assert all(_same(x, y) for x, y in zip(r, c))


def test_hulls_errors_as_the_reference():
    z = Zonotope._trusted(np.zeros(2), np.eye(2))
    for f in (occ._ego_occupancy_hulls_reference, occ._ego_occupancy_hulls_compiled):
        with pytest.raises(occ.InvalidInputError, match="at 0"):
            f([z])
        with pytest.raises(occ.InvalidInputError):
            f([Zonotope._trusted(np.zeros(4), np.eye(4))], length_m=-1.0)


# ----------------------------------------------------------------------------- the switch


def test_the_switch_selects_the_reference(monkeypatch):
    """``kernels.set_enabled(False)`` (as ``SIMPLEX_DRIVE_COMPILED=0``): the references run."""
    from rta.spec import prediction

    called = []
    monkeypatch.setattr(occ, "_ego_occupancy_hulls_compiled", lambda *a, **k: called.append("hulls"))
    monkeypatch.setattr(occ, "_other_vehicles_reach_bounds_compiled", lambda *a, **k: called.append("reach"))
    monkeypatch.setattr(prediction, "_predict_others_compiled", lambda *a, **k: called.append("predict"))
    z = [Zonotope._trusted(np.zeros(4), 0.1 * np.eye(4))]
    S, B = np.array([[0.0, 0.0, 0.0, 10.0]]), [OtherVehicleBounds(slip_max_rad=0.2)]
    try:
        kernels.set_enabled(False)
        assert not pk.active()
        occ.ego_occupancy_hulls(z)
        occ.other_vehicles_reach_bounds(S, B, np.array([0.0, 1.0]))
        assert called == []
    finally:
        kernels.set_enabled(True)
    assert pk.active()
    occ.ego_occupancy_hulls(z)
    occ.other_vehicles_reach_bounds(S, B, np.array([0.0, 1.0]))
    assert called == ["hulls", "reach"]


def test_self_check_and_warm_up():
    assert pk.self_check()
    assert pk.warm_up() and pk.COMPILE_S is not None
