"""The architecture step's values: the Road (the one place lanes are computed), the per-decision
PredictionContext, the stateless Certifier the monitor, the proofs and the trace checker share,
and SafetySpec.check over any flowpipe of the protocol (zonotope or Taylor)."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from reach import Interval, reach_bicycle, reach_bicycle_taylor
from reach.errors import InvalidInputError
from rta.certify import Certifier
from rta.controllers import DUMMY_SLOW, OrcaDrive
from rta.monitor import RuntimeMonitor
from rta.road import Road
from rta.spec import Assumptions, SafetySpec
from rta.spec.prediction import PredictionContext, predict_others, prediction_grid
from rta.world import VehicleState, WorldSet, WorldState


def _world(gap_m: float = 30.0, v_other: float = 10.0) -> WorldState:
    ego = VehicleState(0.0, 4.0, 0.0, 15.0, lane=1)
    others = (VehicleState(gap_m, 4.0, 0.0, v_other, lane=1), VehicleState(-25.0, 8.0, 0.0, 20.0, lane=2),
              VehicleState(12.0, 0.2, 0.05, 14.0, lane=0))
    return WorldState(ego, others)


def test_the_road_is_the_one_lane_computation() -> None:
    road = Road(3, 4.0)
    assert [road.lane_of(y) for y in (-9.0, -1.9, 1.9, 2.1, 6.1, 30.0)] == [0, 0, 0, 1, 2, 2]  # clamped
    assert road.in_lane(5.9, 1) and not road.in_lane(6.0, 1)
    assert (road.y_min_m, road.y_max_m) == (-2.0, 10.0)
    # lanes_covered: every lane whose band [c - w/2, c + w/2) the range overlaps, clamped, and a
    # diverged range does not loop over millions of indices
    rng = np.random.default_rng(0)
    for _ in range(500):
        lo = float(rng.uniform(-8.0, 14.0))
        hi = lo + float(rng.uniform(0.0, 9.0))
        want = {k for k in range(3) if lo < (k + 0.5) * 4.0 and hi > (k - 0.5) * 4.0}
        assert road.lanes_covered(lo, hi) == want, (lo, hi)
    # at the edges: a lane's band is [c - w/2, c + w/2); a range ending exactly on a lane's lower
    # edge does not cover it (measure zero: every range the checks build has a width)
    assert road.lanes_covered(0.0, 2.0) == {0} and road.lanes_covered(2.0, 2.5) == {1}
    assert road.lanes_covered(-2.0, 6.0) == {0, 1}
    assert road.lanes_covered(-1e12, 1e12) == {0, 1, 2}
    assert SafetySpec().road == Road(3, 4.0)
    with pytest.raises(InvalidInputError, match="lanes"):
        Road(0, 4.0)
    with pytest.raises(InvalidInputError, match="lane_width_m"):
        Road(3, float("nan"))


def test_the_context_serves_prefixes_of_one_prediction_and_nothing_stale() -> None:
    A = Assumptions()
    ws = WorldSet.around(_world())
    ctx = PredictionContext(ws, SafetySpec(), A)
    times = 0.1 * np.arange(11)
    front = np.ones(3, dtype=bool)
    p = ctx.prefix(times, frozenset(), front)
    grid = prediction_grid(0.1, 80)
    full = predict_others(ws, Road(), A, grid)
    assert np.array_equal(p.occ_lo, full.occ_lo[:, :11]) and np.array_equal(p.speed_hi, full.speed_hi[:, :11])
    assert len(ctx._grids) == 1
    ctx.prefix(0.1 * np.arange(30), frozenset(), front)  # a longer prefix of the same grid: no new prediction
    assert len(ctx._grids) == 1
    lo, hi = ctx.far(p, frozenset(), front)
    assert np.array_equal(lo, full.occ_lo[:, -1]) and grid[-1] == SafetySpec.STANDING_TAIL_S
    # another world set of the same content is another decision: not served from this one
    other = WorldSet.around(_world())
    assert ctx.serves(ws, A) and not ctx.serves(other, A) and not ctx.serves(ws, dataclasses.replace(A, speed_max_mps=30.0))


def test_the_certifier_is_a_stateless_value_the_monitor_decides_with() -> None:
    cert = Certifier()
    with pytest.raises(dataclasses.FrozenInstanceError):
        cert.substeps = 10  # type: ignore[misc]
    w = _world()
    ws = cert.world_set(w)
    a = cert.recoverable(ws, (1.0, 0.0), context=cert.context(ws))
    b = cert.recoverable(ws, (1.0, 0.0))  # no context: the same verdict, no state carried
    assert (a[0], a[1].describe()) == (b[0], b[1].describe())
    assert np.array_equal(a[2].final_set.center, b[2].final_set.center)
    mon = RuntimeMonitor(DUMMY_SLOW, OrcaDrive())
    assert mon.certifier == cert and mon.spec is mon.certifier.spec and mon.period_s == cert.period_s
    d = mon.decide(w)
    # the monitor's evidence is the certifier's flowpipe of the applied command
    if d.source != "backup":
        fp = d.evidence.flowpipes.get("bc_recovery") or d.evidence.flowpipes.get("ac_recovery")
        ref = cert.recovery_flowpipe(ws, d.command)
        assert fp is not None and np.array_equal(fp.final_set.center, ref.final_set.center)
    # the filter's bisection: the largest recoverable acceleration, lower than what is not recoverable
    tight = WorldState(VehicleState(0.0, 4.0, 0.0, 15.0, lane=1), (VehicleState(38.0, 4.0, 0.0, 0.0, lane=1),))
    wt = cert.world_set(tight)
    got = cert.largest_recoverable(wt, (5.0, 0.0), 6)
    assert got is not None
    (acc, steer), _, v = got
    assert v.ok and steer == 0.0 and acc < 5.0 and not cert.recoverable(wt, (min(acc + 0.2, 5.0), 0.0))[0]
    assert cert.recoverable(wt, (acc, 0.0))[0]


def test_the_spec_checks_a_taylor_flowpipe() -> None:
    spec = SafetySpec()
    A = Assumptions()
    for gap, want in ((60.0, True), (6.5, False)):
        w = WorldState(VehicleState(0.0, 4.0, 0.0, 10.0, lane=1), (VehicleState(gap, 4.0, 0.0, 0.0, crashed=True,
                                                                                  lane=1),))
        ws = WorldSet.around(w)
        U = Interval([0.0, -0.01], [0.5, 0.01])
        tm = reach_bicycle_taylor(ws.ego_set, U, 2)
        zo = reach_bicycle(ws.ego_set, U, 2)
        vt, vz = spec.check(tm, ws, A), spec.check(zo, ws, A)
        assert vt.ok is want and vz.ok is want, (gap, vt.describe(), vz.describe())
        if not want:
            assert vt.violation is not None and vt.violation.kind == "clearance" and vt.violation.vehicle == 0
    with pytest.raises(InvalidInputError, match="flowpipe"):
        spec.check([1, 2, 3], ws, A)  # type: ignore[arg-type]
    assert math.isfinite(tm.times_s[-1])


def test_the_reason_as_data_says_what_its_english_says() -> None:
    """``Decision.why`` names the check that decided, the violation's kind, vehicle and time:
    the same as the English ``reason`` (over a short Table II episode of the headline AC, and
    an AC that raises)."""
    from rta.decision import REASON_CHECKS
    from rta.evaluation import make_controller, run_episode

    words = {"ac": "AC reach safe and recoverable", "ac-recovery": "AC proposal not recoverable",
             "ac-horizon": "leaves phi_safe", "phi-rec": "s not in phi_rec", "progress": "progress rule",
             "ac-fault": "AC raised"}
    ctrl = make_controller("simplex/ppo-shield", 1)
    rec = run_episode(ctrl, 2.0, 0, max_steps=40)
    # the campaign's switch reasons are counted by these labels
    sw = rec.extra["switch_reasons"]
    assert sw and all(k.split(": ")[0] in REASON_CHECKS for k in sw), sw

    class Raising:
        def command(self, world: WorldState) -> tuple[float, float]:
            raise RuntimeError("boom")

    mon = RuntimeMonitor(Raising(), OrcaDrive(), horizon_periods=1)
    history = [*ctrl.monitor.history, mon.decide(_world())]
    seen = set()
    for d in history:
        w = d.why
        seen.add(w.check)
        assert w.check in REASON_CHECKS and words[w.check] in d.reason, (w, d.reason)
        if w.kind not in (None, "no-stop"):
            assert f"{w.kind} at sub-step" in d.reason and f"(t+{w.time_s:.2f} s)" in d.reason, (w, d.reason)
            assert (f"vehicle {w.vehicle}" if w.vehicle >= 0 else "road edge") in d.reason, (w, d.reason)
        assert w.label.startswith(w.check)
    assert {"ac", "ac-recovery", "ac-fault"} <= seen, seen


def test_the_ac_horizon_input_law() -> None:
    """``Certifier.ac_inputs``, the one place the AC's horizon law is written: period 0 the
    proposal; every later period the AC's bound over the ego's box and the others' predicted
    boxes at that time (the measured boxes for an AC that ignores the world); from
    ``backup_after`` on the backup's commands. The monitor, PO4 and the trace checker all use it."""
    from reach import Zonotope

    cert = Certifier()
    w = _world()
    ws = cert.world_set(w)
    seen: list[WorldSet] = []

    class Recording:
        def command(self, world: WorldState) -> tuple[float, float]:
            return (0.0, 0.0)

        def command_set(self, world_set: WorldSet) -> Interval:
            seen.append(world_set)
            return Interval([-1.0, -0.01], [1.0, 0.01])

    law = cert.ac_inputs(ws, Recording(), first=(0.7, 0.002))
    S = Zonotope(ws.ego_set.center + np.array([5.0, 0.0, 0.0, 0.5]), ws.ego_set.generators)
    U0 = law(0, S)
    assert np.array_equal(U0.lower, [0.7, 0.002]) and np.array_equal(U0.upper, [0.7, 0.002]) and not seen
    for period in (1, 2):
        U = law(period, S)
        assert np.array_equal(U.lower, [-1.0, -0.01]) and np.array_equal(U.upper, [1.0, 0.01])
        got = seen[-1]
        h = S.interval_hull()
        assert np.array_equal(got.ego_set.lower, h.lower) and np.array_equal(got.ego_set.upper, h.upper)
        want = cert.predicted_other_sets(ws, period * cert.period_s)
        assert all(np.array_equal(a.lower, b.lower) and np.array_equal(a.upper, b.upper)
                   for a, b in zip(got.other_sets, want, strict=True))
    # an AC that declares its bound ignores the world gets the measured boxes
    Recording.command_set_ignores_world = True  # type: ignore[attr-defined]
    cert.ac_inputs(ws, Recording(), first=(0.7, 0.002))(2, S)
    assert seen[-1].other_sets is ws.other_sets
    # PO4's law: the AC's bound from period 0, the backup's from period k
    po4 = cert.ac_inputs(ws, Recording(), backup_after=2)
    po4(0, S)
    assert seen[-1].other_sets is ws.other_sets
    B = po4(2, S)
    ref = cert.backup.input_set(S)
    assert np.array_equal(B.set.center, ref.set.center) and np.array_equal(B.set.generators, ref.set.generators)
