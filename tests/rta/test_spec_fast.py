"""The phi_safe set check (``SafetySpec.check``), vectorised over vehicles and sub-steps, gives
the verdicts of the check as it was (``tests/rta/_spec_reference.py``) bit for bit: on the checks
of real decisions (Table II episodes, switch and filter mode) and on random worlds and
flowpipes (the ego braking, accelerating, steering off the road, vehicles ahead, beside and
behind, the backup's standing tail); and ``Road.lanes_covered_ranges`` is ``lanes_covered``."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from rta.certify import Certifier
from rta.road import Road
from rta.spec import prediction
from rta.spec.safety import SafetySpec
from rta.testing import world_states
from rta.world import WorldSet

from tests.rta import _spec_reference as ref


def _key(v):
    viol = v.violation
    vk = None if viol is None else (viol.step, repr(viol.time_s), viol.vehicle, viol.kind, repr(viol.gap_m),
                                   repr(viol.required_m))
    return (bool(v.ok), vk, v.checked_vehicles)


def _compare(spec, fp, ws, A, context, standing_tail) -> None:
    got = spec.check(fp, ws, A, context=context, standing_tail=standing_tail)
    want = ref.check(spec, fp, ws, A, context=context, standing_tail=standing_tail)
    assert _key(got) == _key(want)


def test_lanes_covered_ranges_is_lanes_covered() -> None:
    rng = np.random.default_rng(0)
    specials = [-math.inf, math.inf, math.nan, 1e300, -1e300]
    for lanes in (1, 2, 3, 4, 6):
        road = Road(lanes, 4.0)
        a = np.concatenate([rng.uniform(-10, 30, 3000), rng.choice([-2.0, 2.0, 6.0, 10.0], 1000)
                            + rng.choice([0.0, 1e-13, -1e-13, 1e-9], 1000), specials])
        # the bands ending exactly on lane edges (the edge's epsilon) and just beside them
        b = a + np.concatenate([rng.uniform(0, 10, 3000), rng.choice([0.0, 1e-12, 4.0, 8.0], 1000), [1.0] * 5])
        first, last = road.lanes_covered_ranges(a, b)
        for j in range(a.shape[0]):
            assert set(range(int(first[j]), int(last[j]) + 1)) == road.lanes_covered(float(a[j]), float(b[j]))


def test_blind_lanes_is_the_reference() -> None:
    rng = np.random.default_rng(1)
    from rta.spec.assumptions import Assumptions

    A = Assumptions()
    for lanes in (2, 3, 4):
        road = Road(lanes, 4.0)
        for _ in range(400):
            T = int(rng.integers(1, 40))
            y = rng.uniform(-3, 4 * lanes, T)
            H_lo = np.stack([rng.uniform(0, 10, T), y - rng.uniform(1, 3, T)], axis=1)
            H_hi = H_lo + np.stack([np.full(T, 5.0), rng.uniform(2, 6, T)], axis=1)
            C = np.stack([H_lo[:, 0] + 2.5, y + rng.uniform(-0.2, 0.2, T)], axis=1)
            r = rng.uniform(0, 1.5, (T, 2))
            assert prediction.blind_lanes(road, H_lo, H_hi, C - r, C + r, A) == ref.blind_lanes(road, H_lo, H_hi, C - r,
                                                                                               C + r, A)


@pytest.mark.parametrize("intervention,seed", [("switch", 0), ("filter", 1), ("switch", 4)])
def test_the_checks_of_real_decisions_are_unchanged(monkeypatch: pytest.MonkeyPatch, intervention, seed) -> None:
    from rta import closed_loop
    from rta.controllers import ActuatorLimits
    from rta.evaluation import make_controller
    from rta.highway import make_env

    captured = []
    orig = SafetySpec.check

    def spy(self, fp, ws, A=None, *, context=None, standing_tail=False):
        captured.append((self, fp, ws, A, context, standing_tail))
        return orig(self, fp, ws, A, context=context, standing_tail=standing_tail)

    monkeypatch.setattr(SafetySpec, "check", spy)
    ctrl = make_controller("simplex/ppo-shield", 1, intervention)
    ctrl.reset()
    env = make_env(2.0, seed=seed)
    for _ in closed_loop.run(env, closed_loop.policy(ctrl), 30, limits=ActuatorLimits()):
        pass
    monkeypatch.undo()
    assert len(captured) >= 30
    kinds = set()
    for spec, fp, ws, A, context, tail in captured:
        _compare(spec, fp, ws, A, context, tail)
        _compare(spec, fp, ws, A, None, tail)
        kinds.add(spec.check(fp, ws, A, context=context, standing_tail=tail).ok)
    assert kinds == {True, False}  # both verdicts seen


_CERT = Certifier()


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(world=world_states(lanes=3, max_others=7),
       cmd=st.one_of(st.none(), st.tuples(st.floats(-5.0, 3.0), st.floats(-0.4, 0.4))),
       err=st.sampled_from([0.0, 0.3, 1.0]), tail=st.booleans())
def test_random_worlds_and_flowpipes_give_the_reference_verdict(world, cmd, err, tail) -> None:
    ws = WorldSet.around(world, position_m=err, speed_mps=err)
    fp = _CERT.recovery_flowpipe(ws, cmd)
    spec = _CERT.spec
    _compare(spec, fp, ws, _CERT.assumptions, None, tail)
    _compare(spec, fp, ws, _CERT.assumptions, _CERT.context(ws), tail)


@st.composite
def _lane_change_scenes(draw):
    """The ego steering toward a side lane with vehicles behind it there (R3's cut-in), ahead of
    it (R2, the backup's standing tail) and beside it."""
    from rta.world import VehicleState, WorldState

    ego = VehicleState(0.0, 4.0 + draw(st.floats(-1.0, 1.0)), draw(st.floats(-0.1, 0.1)), draw(st.floats(0.0, 20.0)))
    others = []
    for _ in range(draw(st.integers(1, 6))):
        lane = draw(st.integers(0, 2))
        x = draw(st.one_of(st.floats(-45.0, -6.0), st.floats(6.0, 70.0)))
        others.append(VehicleState(x, 4.0 * lane + draw(st.floats(-0.5, 0.5)), draw(st.floats(-0.05, 0.05)),
                                   draw(st.floats(0.0, 25.0))))
    return WorldState(ego, tuple(others))


@settings(max_examples=200, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(world=_lane_change_scenes(), a=st.floats(-5.0, 3.0), d=st.floats(-0.3, 0.3), err=st.sampled_from([0.0, 0.5]),
       backup=st.booleans())
def test_lane_changes_and_standing_tails_give_the_reference_verdict(world, a, d, err, backup) -> None:
    ws = WorldSet.around(world, position_m=err, speed_mps=err)
    fp = _CERT.recovery_flowpipe(ws, None if backup else (a, d))
    tail = _CERT.stopped(fp)
    _compare(_CERT.spec, fp, ws, _CERT.assumptions, _CERT.context(ws), tail)


def test_standing_tails_give_the_reference_verdict() -> None:
    """A standing ego's one-period flowpipe with the tail against vehicles beside (their lateral
    range still widening after the stop) and crashed vehicles rolling back ahead: every verdict
    the reference's, the tail's ``standing`` violation among them."""
    from reach import Interval, reach_bicycle
    from rta.world import VehicleState, WorldState

    kinds = set()
    for x in (-6.0, -2.0, 0.0, 3.0, 6.0, 12.0):
        for y, v, crashed in ((9.25, 0.0, False), (8.6, 0.0, False), (-1.2, 0.0, False), (4.0, -3.0, True),
                              (4.3, -1.0, True), (8.0, 2.0, False), (0.5, -0.5, True)):
            w = WorldState(VehicleState(0.0, 4.0, 0.0, 0.0, lane=1), (VehicleState(x, y, 0.0, v, crashed=crashed),))
            ws = WorldSet.around(w)
            fp = reach_bicycle(ws.ego_set, lambda S: Interval([0.0, 0.0], [0.0, 0.0]), 1, params=_CERT.params)
            for context in (None, _CERT.context(ws)):
                _compare(_CERT.spec, fp, ws, _CERT.assumptions, context, True)
            v_ = _CERT.spec.check(fp, ws, _CERT.assumptions, standing_tail=True)
            kinds.add(None if v_.violation is None else v_.violation.kind)
    assert "standing" in kinds and None in kinds, kinds
