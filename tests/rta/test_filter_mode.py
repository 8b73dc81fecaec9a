"""The monitor's filter mode (minimal intervention), the source table and the progress rule."""

from __future__ import annotations

from dataclasses import replace

import pytest

from reach.errors import InvalidInputError
from rta.controllers import ConstantController, OrcaDrive
from rta.mode_manager import MODE_OF, SOURCES, Mode, Source, mode_of, next_source
from rta.monitor import RuntimeMonitor
from rta.world import VehicleState, WorldState


def test_the_source_table() -> None:
    assert next_source(Mode.AC, None) is Source.AC
    assert next_source(Mode.BC, True) is Source.ORCA
    assert next_source(Mode.BC, False) is Source.BACKUP
    assert next_source(Mode.AC, False, ac_certified=True, filtered=False) is Source.AC
    assert next_source(Mode.AC, False, ac_certified=False, filtered=True) is Source.FILTERED
    assert next_source(Mode.BC, "filtered") is Source.ORCA_FILTERED
    assert next_source(Mode.BC, "creep") is Source.CREEP  # the progress rule's row
    assert set(SOURCES.values()) == set(Source)  # every source has its row
    assert set(MODE_OF) == set(Source) and {s for s in Source if mode_of(s) is Mode.AC} == {Source.AC, Source.FILTERED}
    with pytest.raises(InvalidInputError, match="BC mode"):
        next_source(Mode.BC, None)
    with pytest.raises(InvalidInputError, match="no source"):
        next_source(Mode.AC, None, ac_certified=False, filtered=False)
    with pytest.raises(InvalidInputError, match="intervention"):
        RuntimeMonitor(ConstantController("c", 0.0), OrcaDrive(), intervention="blend")


def _throttle_case() -> tuple[RuntimeMonitor, WorldState]:
    """Full throttle toward a standing car, at the first gap where +5 m/s² is not recoverable."""
    m = RuntimeMonitor(ConstantController("throttle", 5.0, 0.01), OrcaDrive(), horizon_periods=1, intervention="filter")
    for gap in range(20, 200, 2):
        w = WorldState(VehicleState(0, 4, 0, 15.0), (VehicleState(float(gap), 4, 0, 0.0),))
        ws = m.world_set(w)
        if not m.recoverable(ws, (5.0, 0.01))[0] and m.recoverable(ws, (-5.0, 0.01))[0]:
            return m, w
    raise AssertionError("no gap found")


def test_filter_applies_the_largest_recoverable_acceleration_with_the_acs_steering() -> None:
    m, w = _throttle_case()
    d = m.decide(w)
    assert d.source == "ac-filtered" and d.mode is Mode.AC and "filtered" in d.reason
    a, steer = d.command
    assert steer == 0.01 and -5.0 <= a < 5.0
    ws = m.world_set(w)
    assert m.recoverable(ws, (a, steer))[0]  # what is applied is certified
    step = 10.0 / 2 ** m.filter_iterations  # the bisection's resolution over [-5, 5]
    assert not m.recoverable(ws, (a + step, steer))[0]  # and it is the largest within it
    assert d.evidence.filtered is not None and d.evidence.filtered_verdict.ok


def test_switch_mode_hands_the_same_decision_to_the_bc() -> None:
    m, w = _throttle_case()
    m.intervention = "switch"
    m.mode = Mode.AC
    d = m.decide(w)
    assert d.source in ("orca-drive", "backup") and d.mode is Mode.BC


def test_filter_falls_back_to_orca_drive() -> None:
    """Steering into a car beside: no acceleration makes it recoverable; ORCA-Drive's command
    (keep the lane) is."""
    m = RuntimeMonitor(ConstantController("swerve", 5.0, 0.3), OrcaDrive(), horizon_periods=1, intervention="filter")
    d = m.decide(WorldState(VehicleState(0, 4, 0, 15.0), (VehicleState(0, 8, 0, 15.0),)))
    assert d.source == "orca-drive" and d.mode is Mode.BC and d.evidence.filtered is None, d.reason
    assert d.evidence.bc_recovery_verdict.ok


def test_the_progress_rule_lets_orca_drive_pass_a_blockage() -> None:
    """An AC that keeps the ego standing behind crashed cars with a free lane beside: after
    ``progress_periods`` periods ORCA-Drive drives (its command moves the ego and is
    recoverable); with the rule off, the AC keeps it standing."""
    blocked = WorldState(VehicleState(0, 4, 0, 0.0), (VehicleState(12, 4, 0, 0.0, crashed=True),
                                                      VehicleState(18, 4, 0, 0.0, crashed=True)))
    stand = ConstantController("stand", 0.0, 0.0)
    for mode in ("switch", "filter"):
        # the stall trigger alone (the blocked-lane trigger: the test below)
        m = RuntimeMonitor(
            stand, OrcaDrive(), horizon_periods=1, intervention=mode, progress_periods=3, block_lookahead_m=0.0
        )
        sources = [m.decide(blocked).source for _ in range(5)]
        assert sources == ["ac"] * 3 + ["orca-drive"] * 2, sources
        d = m.history[-1]
        assert d.progress_rule and "progress rule" in d.reason and not m.history[2].progress_rule
        assert d.command[0] > 0 or abs(d.command[1]) > 1e-3
        off = RuntimeMonitor(stand, OrcaDrive(), horizon_periods=1, intervention=mode, progress_periods=None)
        assert [off.decide(blocked).source for _ in range(5)] == ["ac"] * 5


def test_the_bc_guard_filters_orca_drives_command_when_asked() -> None:
    """ORCA-Drive proposing more acceleration than is recoverable (a constant +5 BC toward a
    standing car): with ``bc_filter`` its steering is kept with a lower, recoverable
    acceleration (``orca-filtered``); without, the backup brakes."""
    m, w = _throttle_case()
    for bc_filter, expected in ((True, "orca-filtered"), (False, "backup")):
        mon = RuntimeMonitor(ConstantController("faulty", 9.0), ConstantController("bc", 5.0, 0.01), horizon_periods=1,
                             bc_filter=bc_filter)
        mon.mode = Mode.BC
        d = mon.decide(w)
        assert d.source == expected, (bc_filter, d.source, d.reason)
        if bc_filter:
            a, steer = d.command
            assert steer == 0.01 and a < 5.0 and mon.recoverable(mon.world_set(w), d.command)[0]
            assert d.evidence.bc_filtered_verdict.ok


def test_the_progress_rule_creeps_out_where_orca_drive_stands() -> None:
    """Standing 1.5 m behind crashed cars in an outer lane: ORCA-Drive's constraints leave it
    no velocity (it commands (0, 0)); the progress rule creeps toward the target lane's centre
    (lane 1: from lane 2 to the left, from lane 0 to the right) with a positive acceleration
    whose recoverability was checked (its evidence). With the creep off the AC keeps the ego
    standing."""
    stand = ConstantController("stand", 0.0, 0.0)
    for y, sign in ((8.0, -1.0), (0.0, 1.0)):
        crashed = (VehicleState(6.5, y, 0, 0.0, crashed=True), VehicleState(12.5, y, 0, 0.0, crashed=True))
        w = WorldState(VehicleState(0, y, 0, 0.0, lane=int(y // 4)), crashed)
        assert OrcaDrive().command(w) == (0.0, 0.0)
        m = RuntimeMonitor(stand, OrcaDrive(), horizon_periods=1, progress_periods=2)
        d = [m.decide(w) for _ in range(3)][-1]
        assert d.source == "creep" and d.progress_rule and "creeping toward lane 1" in d.reason, d.reason
        assert d.command[0] > 1e-3 and sign * d.command[1] > 0.0
        assert d.evidence.creep is not None and d.evidence.creep_verdict.ok
        m = RuntimeMonitor(stand, OrcaDrive(), horizon_periods=1, progress_periods=2, creep_accel_mps2=0.0)
        assert [m.decide(w).source for _ in range(3)] == ["ac"] * 3


def test_the_progress_rule_hands_over_before_a_blocked_lane() -> None:
    """Crashed cars 40 m ahead in the ego's lane (the outer one), the target lane beside free:
    an AC that keeps its lane at 12 m/s is replaced at once by ORCA-Drive, which plans the
    target lane (liveness); with no vehicle standing ahead, or the look-ahead off, the AC keeps
    driving."""
    crashed = (VehicleState(40.0, 8, 0, 0.0, crashed=True), VehicleState(46.0, 8, 0, 0.0, crashed=True))
    blocked = WorldState(VehicleState(0, 8, 0, 12.0, lane=2), crashed)
    moving = WorldState(
        VehicleState(0, 8, 0, 12.0, lane=2), tuple(replace(o, crashed=False, speed_mps=12.0) for o in crashed)
    )
    keep = ConstantController("keep", 0.0, 0.0)
    m = RuntimeMonitor(keep, OrcaDrive(), horizon_periods=1)
    d = m.decide(blocked)
    assert d.source == "orca-drive" and d.progress_rule and "plans lane 1" in d.reason, d.reason
    assert d.command[1] < 0.0  # toward y = 4
    assert RuntimeMonitor(keep, OrcaDrive(), horizon_periods=1).decide(moving).source == "ac"
    off = RuntimeMonitor(keep, OrcaDrive(), horizon_periods=1, block_lookahead_m=0.0)
    assert off.decide(blocked).source == "ac"


def test_the_progress_rule_creeps_out_in_bc_when_slow_behind_a_block() -> None:
    """Rolling at 2.5 m/s toward crashed cars 9 m ahead in the outer lane with an AC whose
    full throttle is not recoverable: in BC the progress rule replaces the BC's command by the
    creep toward the free lane beside (steering toward y = 4, braking allowed while the ego
    rolls), its recoverability checked; with the creep off, the composite BC drives."""
    crashed = (VehicleState(9.0, 8, 0, 0.0, crashed=True), VehicleState(15.0, 8, 0, 0.0, crashed=True))
    w = WorldState(VehicleState(0, 8, 0, 2.5, lane=2), crashed)
    throttle = ConstantController("throttle", 5.0, 0.0)
    m = RuntimeMonitor(throttle, OrcaDrive(), horizon_periods=1)
    d = m.decide(w)
    assert d.mode is Mode.BC and d.source == "creep" and d.progress_rule, d.reason
    assert "creeping toward lane 1" in d.reason and d.command[1] < 0.0
    assert d.evidence.creep is not None and d.evidence.creep_verdict.ok
    assert m.recoverable(m.world_set(w), d.command)[0]
    off = RuntimeMonitor(throttle, OrcaDrive(), horizon_periods=1, creep_accel_mps2=0.0).decide(w)
    assert off.source in ("orca-drive", "backup") and not off.progress_rule, off.reason


def test_the_creep_heads_for_the_target_lane_when_straddling_from_a_blocked_one() -> None:
    """The ego stands across the line between lane 0 (blocked by crashed cars ahead) and the
    target lane 1 (its centre by rounding): the creep heads for lane 1's centre (steering to
    the left), not back into the blocked lane."""
    crashed = (VehicleState(6.5, 0, 0, 0.0, crashed=True), VehicleState(12.5, 0, 0, 0.0, crashed=True))
    w = WorldState(VehicleState(0, 2.3, 0, 0.0, lane=1), crashed)
    stand = ConstantController("stand", 0.0, 0.0)
    m = RuntimeMonitor(stand, ConstantController("bc-stand", 0.0, 0.0), horizon_periods=1, progress_periods=2)
    d = [m.decide(w) for _ in range(3)][-1]
    assert d.source == "creep" and "creeping toward lane 1" in d.reason, d.reason
    assert d.command[0] > 1e-3 and d.command[1] > 0.0


def test_the_progress_rule_filters_orca_drives_command() -> None:
    """A stalled ego (slower than the stall speed, no gain) whose BC proposes more acceleration
    than is recoverable toward a standing car: the rule applies the BC's steering with the
    largest recoverable acceleration (``orca-filtered``), not the creep."""
    _, w = _throttle_case()
    m = RuntimeMonitor(ConstantController("brake", -5.0, 0.0), ConstantController("bc", 5.0, 0.01), horizon_periods=1,
                       progress_periods=1, stall_speed_mps=16.0, resume_speed_mps=20.0)
    d = [m.decide(w) for _ in range(2)][-1]
    assert d.source == "orca-filtered" and d.progress_rule and "progress rule" in d.reason, d.reason
    a, steer = d.command
    assert steer == 0.01 and a < 5.0 and m.recoverable(m.world_set(w), d.command)[0]
    assert d.evidence.bc_filtered_verdict.ok
