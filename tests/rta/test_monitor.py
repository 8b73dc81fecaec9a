"""The runtime monitor on hand-built world states whose answer is known, AC faults, replay."""

from __future__ import annotations

import math
import time

import numpy as np
import pytest

from reach.errors import InvalidInputError
from rta.controllers import DUMMY_AGGRESSIVE, DUMMY_SLOW, ConstantController, OrcaDrive
from rta.mode_manager import Mode
from rta import ac_check
from rta.decision import DecisionPass
from rta.monitor import BrakeInLane, RuntimeMonitor
from rta.world import VehicleState, WorldSet, WorldState

OPEN = WorldState(VehicleState(0, 4, 0, 20), (VehicleState(150, 4, 0, 15), VehicleState(-80, 0, 0, 15)))


def test_open_road_gives_the_ac_control() -> None:
    m = RuntimeMonitor(DUMMY_SLOW, OrcaDrive())
    d = m.decide(OPEN)
    assert d.mode is Mode.AC and d.source == "ac" and d.command == (0.5, 0.0)
    assert d.checks["ac_horizon"].ok and d.checks["ac_recovery"].ok


@pytest.mark.parametrize("k", [1, 4])
def test_stopped_car_ahead_switches_to_bc_before_the_reach_set_touches_it(k: int) -> None:
    """Approach a stopped car: the monitor hands over while braking can still stop short."""
    m = RuntimeMonitor(DUMMY_AGGRESSIVE, OrcaDrive(), horizon_periods=k)
    m.mode = Mode.AC
    bk = BrakeInLane()
    x_stop = 70.0
    ego_x, v = 0.0, 20.0
    switched_at = None
    for _ in range(40):
        w = WorldState(VehicleState(ego_x, 4, 0, v), (VehicleState(x_stop, 4, 0, 0.0),))
        d = m.decide(w)
        if d.mode is Mode.BC:
            switched_at = ego_x
            break
        # the AC drives: constant acceleration, speed capped at 20 m/s by the scenario
        ego_x += v * 0.5 + 0.5 * 5.0 * 0.25
        v = min(v + 2.5, 20.0)
    assert switched_at is not None
    # at the switch, braking from here stops before the car
    stop = switched_at + 2.5 + v * v / (2 * bk.brake_mps2)
    assert stop < x_stop - 2.5
    assert not d.checks["ac_horizon"].ok or not d.checks.get("ac_recovery", d.checks["ac_horizon"]).ok


@pytest.mark.parametrize(
    "fault,expect",
    [
        ("raise", "AC raised RuntimeError"),
        ("nan", "non-finite"),
        ("range", "outside the actuator box"),
        ("late", "answered late"),
        ("shape", "expected (accel_mps2, steering_rad)"),
        ("set", "AC command_set failed"),
    ],
)
def test_every_ac_fault_gives_the_bc_control_with_its_reason(fault: str, expect: str) -> None:
    class Faulty:
        name = "faulty"

        def command(self, world):
            if fault == "raise":
                raise RuntimeError("boom")
            if fault == "nan":
                return (math.nan, 0.0)
            if fault == "range":
                return (9.0, 0.0)
            if fault == "late":
                time.sleep(0.05)
                return (0.0, 0.0)
            if fault == "set":
                return (0.5, 0.0)
            return (1.0,)

        def command_set(self, ws):
            if fault == "set":
                raise FloatingPointError("bound overflow")
            return DUMMY_SLOW.command_set(ws)

    m = RuntimeMonitor(Faulty(), OrcaDrive(), ac_time_budget_s=0.01)
    m.mode = Mode.AC
    d = m.decide(OPEN)
    assert d.mode is Mode.BC and d.source in ("orca-drive", "backup")
    assert expect in d.reason and d.ac_fault is not None


def test_bc_fault_is_reported_and_the_backup_drives() -> None:
    class BadBC:
        def command(self, world):
            raise ValueError("bc broke")

    m = RuntimeMonitor(ConstantController("hard", 5.0, 0.5), BadBC())
    d = m.decide(WorldState(VehicleState(0, 8, 0.2, 20)))
    assert d.source == "backup" and "BC FAULT" in d.reason


def test_decisions_replay_to_the_same_modes() -> None:
    worlds = [WorldState(VehicleState(20.0 * k * 0.5, 4, 0, 20), (VehicleState(90, 4, 0, 5.0),)) for k in range(8)]
    m1 = RuntimeMonitor(DUMMY_AGGRESSIVE, OrcaDrive())
    first = [m1.decide(w) for w in worlds]
    m2 = RuntimeMonitor(DUMMY_AGGRESSIVE, OrcaDrive())
    again = [m2.decide(d.world) for d in first]
    assert [d.mode for d in first] == [d.mode for d in again]
    assert [d.command for d in first] == [d.command for d in again]


def test_backup_input_set_contains_the_concrete_backup_command() -> None:
    bk = BrakeInLane()
    ws = WorldSet.around(WorldState(VehicleState(0, 4, 0.05, 2.0)), position_m=0.2, heading_rad=0.03, speed_mps=1.5)
    cis = bk.input_set(ws.ego_set)
    U = cis.set
    rng = np.random.default_rng(0)
    G = ws.ego_set.generators
    knee = np.zeros(G.shape[1])
    knee[3] = (2.5 - 2.0) / 1.5  # the speed at the backup's knee, brake * dt
    samples = [rng.uniform(-1, 1, size=G.shape[1]) for _ in range(500)]
    samples += [np.array(c, dtype=float) for c in np.ndindex(*(2,) * G.shape[1])]  # 0/1 corners
    samples += [2 * c - 1 for c in samples[500:]] + [knee]
    for alpha in samples:
        s = ws.ego_set.center + G @ alpha
        a, d = bk.command(WorldState(VehicleState(*s)))
        # the concrete command is the input set's point for the same factors (plus own factors)
        base = U.center + U.generators[:, : G.shape[1]] @ alpha
        own = U.generators[:, G.shape[1]:]
        r = np.abs(own).sum(axis=1)
        assert abs(a - base[0]) <= r[0] + 1e-9 and abs(d - base[1]) <= r[1] + 1e-9


def test_bad_horizon() -> None:
    with pytest.raises(InvalidInputError, match="expected horizon_periods an int >= 1"):
        RuntimeMonitor(DUMMY_SLOW, OrcaDrive(), horizon_periods=0)


def test_first_period_uses_the_acs_actual_command() -> None:
    """Full throttle toward a leader 30 m ahead: R(s, AC, 4Δt) with the actual +5 m/s² first
    period reaches the leader's predicted occupancy at its last sub-step; a zero first command
    would not (checked below), and braking after one period of +5 is still safe: only the horizon
    check decides."""
    m = RuntimeMonitor(ConstantController("throttle", 5.0, 0.0), OrcaDrive())
    m.mode = Mode.AC
    w = WorldState(VehicleState(0, 4, 0, 10), (VehicleState(30.0, 4, 0, 10.0),))
    ws = m.world_set(w)
    assert m.spec.check(m.ac_horizon_flowpipe(ws, (0.0, 0.0)), ws, m.assumptions).ok
    assert m.recoverable(ws, (5.0, 0.0))[0]
    d = m.decide(w)
    assert d.mode is Mode.BC and not d.checks["ac_horizon"].ok
    assert d.checks["ac_horizon"].violation.step == 20


def test_later_periods_bound_the_ac_over_predicted_others() -> None:
    """The AC's command_set for a later period sees the others where they may be then."""
    m = RuntimeMonitor(DUMMY_SLOW, OrcaDrive())
    w = WorldState(VehicleState(0, 4, 0, 20), (VehicleState(30, 4, 0, 15.0),))
    ws = m.world_set(w)
    for t in (0.5, 1.0, 1.5):
        (box,) = m.predicted_other_sets(ws, t)
        for a in (-6.0, 0.0, 6.0):  # the assumption's acceleration extremes, and cruising
            v = max(15.0 + a * t, 0.0)
            x = 30 + 15.0 * t + 0.5 * a * t * t if 15.0 + a * t >= 0 else 30 + 15.0**2 / (2 * -a)
            assert box.contains_point([x, 4.0, 0.0, min(v, 40.0)], tol=1e-9)


@pytest.mark.parametrize("speed_error", [0.01, 0.1, 0.3])
def test_backup_stops_a_set_with_measurement_error(speed_error: float) -> None:
    """With speed measurement error the backup's flowpipe still ends stopped (the speed
    saturation bound at v = 0 is exact over the set's factors), so the monitor can certify
    BK and keep the AC; before that bound the speed set grew at every period near zero."""
    from rta.spec import Assumptions

    world = WorldState(VehicleState(0.0, 4.0, 0.0, 20.0), (VehicleState(80.0, 4.0, 0.0, 15.0),))
    m = RuntimeMonitor(
        DUMMY_SLOW, OrcaDrive(), assumptions=Assumptions(position_error_m=0.1, speed_error_mps=speed_error)
    )
    fp = m.recovery_flowpipe(m.world_set(world), None)
    h = fp.final_set.interval_hull()
    assert abs(h.upper[3]) < 1e-3 and abs(h.lower[3]) < 1e-3
    assert m.decide(world).mode is Mode.AC


@pytest.mark.parametrize("ac", [DUMMY_SLOW, DUMMY_AGGRESSIVE], ids=["slow", "aggressive"])
def test_one_period_shortcut_agrees_with_the_general_horizon_check(ac: object) -> None:
    """k = 1 reads R(s, AC, Δt) off the recovery flowpipe; the general path computes it on
    its own. Both must reach the same verdicts (leader ahead at every distance, a car
    beside, a follower), on both sides of the switch."""
    m = RuntimeMonitor(ac, OrcaDrive(), horizon_periods=1)
    seen = set()
    for gap in range(10, 160, 6):
        for others in (
            (VehicleState(gap, 4, 0, 5.0),),
            (VehicleState(gap, 4, 0, 15.0), VehicleState(gap / 4, 0, 0.05, 15.0)),
            (VehicleState(-gap / 2, 4, 0, 22.0),),
        ):
            w = WorldState(VehicleState(0, 4, 0, 18.0), others)
            ws = m.world_set(w)
            prop, fault = m.propose(w)
            assert fault is None and prop is not None
            ok1, why1 = ac_check.check_one_period(m, DecisionPass(w, ws, m.certifier.context(ws)), prop)
            ok2, why2, f2 = ac_check.check_horizon(m, DecisionPass(w, ws, m.certifier.context(ws)), prop)
            assert f2 is None
            assert ok1 == ok2, (gap, others, why1, why2)
            assert why1.split(":")[0] == why2.split(":")[0], (why1, why2)
            seen.add(ok1)
    assert seen == {True, False}  # the worlds cover both verdicts


@pytest.mark.parametrize("k", [1, 2])
def test_harder_acceleration_needs_more_room_to_be_recoverable(k: int) -> None:
    """The smallest gap to a stopped car at which the monitor keeps the AC grows with the AC's
    first-period acceleration: R(R(s, u, Δt), BK, ∞) is computed with the proposal u itself.
    (At 10 m/s: +5 m/s² for 0.5 s then full braking needs about 5.7 m more than +0.5 m/s².)"""

    def smallest_gap(ac: object) -> float:
        for gap10 in range(100, 1000):
            gap = gap10 / 10.0
            # the progress rule off: it would hand a lane blocked by a standing car to ORCA-Drive
            m = RuntimeMonitor(ac, OrcaDrive(), horizon_periods=k, progress_periods=None)
            m.mode = Mode.AC
            if m.decide(WorldState(VehicleState(0, 4, 0, 10.0), (VehicleState(gap, 4, 0, 0.0),))).mode is Mode.AC:
                return gap
        raise AssertionError("the AC is never kept")

    slow, aggressive = smallest_gap(DUMMY_SLOW), smallest_gap(DUMMY_AGGRESSIVE)
    assert aggressive - slow > 3.0, (slow, aggressive)


@pytest.mark.parametrize("gap_m", [23.0, 25.0, 27.0])
def test_later_periods_use_the_acs_command_set_not_its_first_command(gap_m: float) -> None:
    """k = 4, a bang-bang AC (0 then +5 m/s²) behind a leader 23-27 m ahead at the same 10 m/s:
    its first command alone is safe for four periods, its command set (the hull: up to +5) is
    not — the monitor hands over, on a violation after the first period."""
    from rta.registry import BangBang

    m = RuntimeMonitor(BangBang((0.0, 0.0), (5.0, 0.0), every=1), OrcaDrive(), horizon_periods=4)
    m.mode = Mode.AC
    w = WorldState(VehicleState(0, 4, 0, 10.0), (VehicleState(gap_m, 4, 0, 10.0),))
    ws = m.world_set(w)
    assert m.spec.check(m.recovery_flowpipe(ws, (0.0, 0.0)), ws, m.assumptions).ok  # the first command is recoverable
    d = m.decide(w)
    assert d.mode is Mode.BC and not d.checks["ac_horizon"].ok
    assert d.checks["ac_horizon"].violation.step > 5  # in a later period: the command set's doing
