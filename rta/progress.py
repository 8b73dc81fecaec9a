"""The monitor's progress rule (liveness, not safety): when the ego is slow without gaining
speed, or stands behind a standing vehicle that blocks its lane, the BC drives — ORCA-Drive's
command when it is recoverable and moves the ego, else a creep toward an adjacent lane's centre
— until the ego is faster than the monitor's ``resume_speed_mps``. Only a recoverable command
replaces another, so the invariant is unchanged (``proofs/theorem1.md``).

The rule's configuration is the monitor's (``progress_periods``, ``stall_speed_mps``,
``resume_speed_mps``, ``creep_accel_mps2``, ``block_lookahead_m``); its episode state is here.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from rta.constants import TARGET_LANE
from rta.decision import DecisionPass
from rta.mode_manager import Mode, Source, mode_of, next_source
from rta.world import WorldState

__all__ = ["ProgressRule"]

_CREEP_FIRST_MPS = 4.0  # below this speed, behind a block, the progress rule tries the creep first
_CREEP_ROLLING_MPS = 0.5  # the creep may brake while the ego rolls faster than this (its steering acts)


def _blocked_why(lane: int | None) -> str:
    return f"a standing vehicle ahead in the ego's lane and ORCA-Drive plans lane {lane}"


class ProgressRule:
    """The progress rule's episode state and its decision (see the module docstring): ``mon``
    is the deciding :class:`~rta.monitor.RuntimeMonitor` (its configuration, its BC command
    and filter)."""

    def __init__(self) -> None:
        self.reset()

    def reset(self) -> None:
        self.stalled = 0  # consecutive slow periods without a speed gain
        self.v_prev: float | None = None
        self.hold = False

    def apply(self, mon: Any, p: DecisionPass, mode: Mode, source: Source, cmd: tuple[float, float],
              reason: str) -> tuple[Mode, Source, tuple[float, float], str, bool]:
        """Liveness: after ``progress_periods`` slow periods without a speed gain, or while a
        standing vehicle blocks the ego's lane ahead and ORCA-Drive plans another lane
        (:meth:`_blocked_ahead`), ORCA-Drive drives while its command is recoverable and moves
        the ego (else the creep, :meth:`_creep`), until the ego is faster than
        ``resume_speed_mps``. Only a recoverable command replaces another, so the invariant is
        unchanged."""
        v = p.world.ego.speed_mps
        stalled_before = self.stalled  # slow periods without a speed gain before this decision
        # a slow period that does not speed the ego up (whoever drove) counts toward the rule; an
        # AC that accelerates from a low speed is making progress
        slow = v < mon.stall_speed_mps and (self.v_prev is None or v < self.v_prev + mon.progress_gain_mps)
        self.stalled = self.stalled + 1 if slow else 0
        self.v_prev = v
        if self.hold and v >= mon.resume_speed_mps:
            self.hold = False
        assert mon.progress_periods is not None
        if source not in (Source.AC, Source.FILTERED):
            # in BC, slow behind a block: the creep, when recoverable, turns the ego out (ORCA-Drive
            # this close tends to steer away from the standing vehicle, back into the blocked lane)
            blocked = self._blocked_ahead(mon, p.world) if v < _CREEP_FIRST_MPS else None
            creep = self._creep(mon, p) if blocked is not None else None
            if creep is None:
                return mode, source, cmd, reason, False
            return self._creep_decision(creep, f"{_blocked_why(blocked)}: ",
                                        f" (instead of {source.value}'s ({cmd[0]:.2f}, {cmd[1]:.3f}))")
        blocked = self._blocked_ahead(mon, p.world)
        if not (self.hold or blocked is not None or stalled_before >= mon.progress_periods):
            return mode, source, cmd, reason, False
        why = (_blocked_why(blocked) if blocked is not None
               else f"the ego was slow for {mon.progress_periods} periods without speeding up")
        if blocked is not None and v < _CREEP_FIRST_MPS:
            # slow behind a block: turn out by the creep before ORCA-Drive (which, this close,
            # tends to steer away from the standing vehicle and back into the blocked lane)
            creep = self._creep(mon, p)
            if creep is not None:
                return self._creep_decision(creep, f"{why}: ")
        bc_ok, bc_cmd, bc_fault = mon.bc_command(p)
        if bc_ok is False and bc_fault is None and not mon.bc_filter:
            # ORCA-Drive's steering with the largest recoverable acceleration (e.g. braking while
            # it turns out of a blocked lane beside a slower vehicle)
            low = mon.filtered(p, bc_cmd, "bc_filtered")
            if low is not None:
                bc_ok, bc_cmd = "filtered", low
        moves = bc_cmd[0] > 1e-3 or abs(bc_cmd[1]) > 1e-3
        if not (bc_ok in (True, "filtered") and moves and bc_fault is None):
            creep = self._creep(mon, p)
            if creep is None:
                return mode, source, cmd, reason, False
            return self._creep_decision(
                creep, f"{why}, and ORCA-Drive's command ({bc_cmd[0]:.2f}, {bc_cmd[1]:.3f}) does not move it: ")
        self.hold = True
        self.stalled = 0
        src = next_source(Mode.BC, bc_ok)  # ORCA-Drive's command or its filtered one (SOURCES)
        if src is Source.ORCA_FILTERED:
            return (mode_of(src), src, bc_cmd,
                    f"BC (orca-filtered): progress rule: {why}; ORCA-Drive's command is not recoverable, its steering "
                    f"with acceleration {bc_cmd[0]:.2f} ({bc_cmd[0]:.2f}, {bc_cmd[1]:.3f}) moves the ego and is", True)
        return (mode_of(src), src, bc_cmd,
                f"BC (orca-drive): progress rule: {why}, and ORCA-Drive's command ({bc_cmd[0]:.2f}, {bc_cmd[1]:.3f}) "
                f"moves it and is recoverable", True)

    def _creep_decision(self, creep: tuple[tuple[float, float], int], why: str,
                        after: str = "") -> tuple[Mode, Source, tuple[float, float], str, bool]:
        """The progress rule's decision for the creep's ``((accel, steering), lane)``."""
        self.hold = True
        self.stalled = 0
        (a, d), lane = creep
        reason = f"BC (creep): progress rule: {why}creeping toward lane {lane} with ({a:.2f}, {d:.3f}), recoverable"
        src = next_source(Mode.BC, "creep")  # SOURCES' progress-rule row
        return mode_of(src), src, (a, d), reason + after, True

    def _standing_ahead(self, mon: Any, world: WorldState, lane: int) -> bool:
        """A standing or crashed vehicle in ``lane`` within ``block_lookahead_m`` ahead of the ego."""
        ego, road = world.ego, mon.spec.road
        return any((o.crashed or o.speed_mps < 1.0) and road.in_lane(o.y_m, lane)
                   and 0.0 < o.x_m - ego.x_m < mon.block_lookahead_m for o in world.others)

    def _blocked_ahead(self, mon: Any, world: WorldState) -> int | None:
        """The lane ORCA-Drive plans to leave a blocked lane for: a standing or crashed vehicle
        ahead in the ego's lane within ``block_lookahead_m`` while ORCA-Drive's preferred lane
        is another one (``None`` otherwise, or with ``block_lookahead_m = 0``)."""
        if mon.block_lookahead_m <= 0.0 or not hasattr(mon.baseline, "preferred_lane"):
            return None
        lane = mon.spec.road.lane_of(world.ego.y_m)
        if not self._standing_ahead(mon, world, lane):
            return None
        try:
            plan = int(mon.baseline.preferred_lane(world))
        except Exception:  # a BC fault is handled where its command is asked for
            return None
        return plan if plan != lane else None

    def _creep(self, mon: Any, p: DecisionPass) -> tuple[tuple[float, float], int] | None:
        """The progress rule's way out of a standstill ORCA-Drive does not leave (e.g. close
        behind crashed vehicles, where its constraints leave no velocity): steer toward the
        centre of a lane without a standing vehicle ahead — the current or an adjacent one, the
        target lane first, then the nearest — and move with the largest recoverable
        acceleration up to ``creep_accel_mps2`` (the monitor's filter bisection,
        :meth:`rta.certify.Certifier.largest_recoverable` on the same
        reach and spec check; braking is accepted while the ego rolls, its steering acts).
        ``None`` when no such command moves the ego."""
        if mon.creep_accel_mps2 <= 0.0:
            return None
        ego = p.world.ego
        road = mon.spec.road
        w = road.lane_width_m
        lane = road.lane_of(ego.y_m)
        target = getattr(getattr(mon.baseline, "config", None), "target_lane", None)
        target = TARGET_LANE if target is None else int(target)
        standing = [o for o in p.world.others if (o.crashed or o.speed_mps < 1.0) and o.x_m > ego.x_m]
        # the current lane only while the ego is off its centre (else the creep would go straight)
        lanes = [k for k in (lane - 1, lane, lane + 1)
                 if 0 <= k < road.lanes and not self._standing_ahead(mon, p.world, k)
                 and (k != lane or abs(ego.y_m - road.lane_center(k)) > 0.5)]
        lanes.sort(key=lambda k: (abs(k - target), abs(road.lane_center(k) - ego.y_m), k))
        # the room before a standing vehicle the ego's footprint would run into, straight on
        room = min((o.x_m - o.length_m / 2 - (ego.x_m + ego.length_m / 2) for o in standing
                    if abs(o.y_m - ego.y_m) < 0.5 * (o.width_m + ego.width_m) + 0.5), default=math.inf)
        for k in lanes:
            # head for the lane centre over about two lane widths of travel, or over the room left
            # before a standing vehicle ahead when that is less, steering hard at a standstill (the
            # bicycle turns only while it moves)
            want = math.atan2(road.lane_center(k) - ego.y_m, max(min(2.0 * w, room), 1.0))
            steer = float(
                np.clip(2.0 * (want - ego.heading_rad), -mon.limits.steering_max_rad, mon.limits.steering_max_rad)
            )
            got = mon.filtered(p, (mon.creep_accel_mps2, steer), name="creep")
            # it moves the ego: accelerating, or steering while the ego still rolls (braking)
            if got is not None and (got[0] > 1e-3 or ego.speed_mps > _CREEP_ROLLING_MPS):
                return got, k
        return None
