"""The declared model of the other vehicles. Every guarantee the toolkit states is
conditional on it (see docs/assumptions.md).

Defaults come from highway-env's IDM/MOBIL vehicles: ``IDMVehicle.act`` clips the
acceleration to ``±ACC_MAX = ±6 m/s²``; speeds stay below 40.6 m/s (``Vehicle.MAX_SPEED`` plus
the overshoot of its speed clip over one 0.1 s sub-step), and
below 0 only for a vehicle backing away from one ahead (IDM reverses within its jam distance:
the chain bound, ``chain_gap_max_m`` and ``reverse_speed_max_mps``); a crashed vehicle moves by
``a = -v``; every vehicle moves along ``heading + beta`` (slip); lane keeping by ``steering_control`` keeps the
centre near the lane centre,
and a lane change is visible in the heading. ``steering_control`` clips the heading reference
to the lane heading ``± pi/4`` and the heading moves toward that reference without overshoot,
so ``|heading| <= pi/4`` on a straight road: the lane-change heading bound (a slow vehicle
changing lanes reaches it; 0.5 rad, the bound before, was exceeded — 0.68 rad measured).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields
from typing import Any

from reach import OtherVehicleBounds
from reach.errors import InvalidInputError, UnknownOptionError
from rta.constants import LANE_WIDTH_M

__all__ = ["Assumptions"]


@dataclass(frozen=True)
class Assumptions:
    """Bounds on the behaviour of every other vehicle, and on measurement errors.

    Attributes:
        accel_min_mps2, accel_max_mps2: longitudinal acceleration (IDM: ±6).
        speed_min_mps, speed_max_mps: the kinematic speed range (min 0; moving backwards is
            the chain bound's). highway-env's ``clip_actions`` limits the acceleration only once a
            vehicle is above ``MAX_SPEED`` (40 m/s), so a vehicle accelerating at ``ACC_MAX``
            overshoots it by one simulation sub-step of it: 40 + 6 x 0.1 m/s at 10 Hz or more
            (``tests/rta/test_never_silent.py``; a cap of 40 was reported as a violation).
        heading_max_rad: |heading| of a lane-keeping vehicle over the horizon.
        lane_change_heading_max_rad: |heading| of a vehicle that is changing lanes.
        lane_tolerance_m: a lane-keeping vehicle's centre stays within this of its lane centre.
        lane_change_heading_threshold_rad: a vehicle whose |heading| exceeds this (or whose
            centre is off its lane centre by more than the tolerance) is taken to be changing
            lanes, toward the side its heading points to; its band then spans both lanes.
        position_error_m, heading_error_rad, speed_error_mps: measurement error bounds on
            every vehicle's state (the world set's half-widths).
        slip_max_rad: the largest slip angle ``beta = arctan(tan(delta) / 2)`` of a vehicle
            (highway-env moves it along ``heading + beta``; its steering clip ``pi/3`` gives
            0.714 rad); with ``heading_gain_per_s``, ``lateral_gain_per_s`` and
            ``heading_ref_max_rad`` (``steering_control``'s ``KP_HEADING``, ``KP_LATERAL`` and
            reference clip) it bounds the direction of motion by speed.
        reverse_speed_max_mps: how fast a vehicle may move backwards (IDM reverses when it
            stands closer to its leader than its jam distance: -3.35 m/s measured in a queue).
        chain_gap_max_m: a vehicle's centre stays at most this far behind the lowest position
            reached so far by any vehicle ahead of it in its band — how it runs into a
            standing vehicle, or backs away from one (11.50 m measured, below its kinematic bound).
        impact_push_s: a vehicle that runs into the one ahead pushes it beyond touching by at
            most this times its speed: highway-env's ``impact`` is half the overlap predicted
            over one 0.1 s sub-step, at most half the relative displacement (derived; 0.068 m
            measured at 8 m/s, against 0.4 m allowed).
        lane_visibility_margin_m: a lane-keeping vehicle takes the ego into account when it
            decides to change into a lane only if the ego's centre is within half a lane
            width plus this margin of that lane's centre (highway-env's MOBIL:
            ``Road.neighbour_vehicles`` uses ``on_lane(..., margin=1)``). While the ego's
            footprint overlaps a lane from farther away, every lane-keeping vehicle next to
            that lane may change into it (``SafetySpec.y_band``'s ``blind_lanes``).
    """

    accel_min_mps2: float = -6.0
    accel_max_mps2: float = 6.0
    speed_min_mps: float = 0.0
    speed_max_mps: float = 40.0 + 6.0 * 0.1
    heading_max_rad: float = 0.2
    lane_change_heading_max_rad: float = math.pi / 4
    lane_tolerance_m: float = 0.6
    lane_change_heading_threshold_rad: float = 0.03
    position_error_m: float = 0.0
    heading_error_rad: float = 0.0
    speed_error_mps: float = 0.0
    lane_visibility_margin_m: float = 1.0
    slip_max_rad: float = math.atan(math.tan(math.pi / 3) / 2)
    heading_gain_per_s: float = 5.0
    lateral_gain_per_s: float = 1.0 / 0.6
    heading_ref_max_rad: float = math.pi / 4
    reverse_speed_max_mps: float = 3.6
    chain_gap_max_m: float = 12.5
    impact_push_s: float = 0.05

    def __post_init__(self) -> None:
        for f in fields(self):
            v = getattr(self, f.name)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
                raise InvalidInputError(f"Assumptions: expected {f.name} a finite number, got {v!r}")
        if not self.accel_min_mps2 <= 0 <= self.accel_max_mps2:
            raise InvalidInputError(
                f"Assumptions: expected accel_min <= 0 <= accel_max, got {self.accel_min_mps2}, {self.accel_max_mps2}"
            )
        if not 0 <= self.speed_min_mps <= self.speed_max_mps:
            raise InvalidInputError(
                f"Assumptions: expected 0 <= speed_min <= speed_max, got {self.speed_min_mps}, {self.speed_max_mps}"
            )
        for name in ("heading_max_rad", "lane_change_heading_max_rad"):
            if not 0 <= getattr(self, name) < math.pi / 2:
                raise InvalidInputError(f"Assumptions: expected 0 <= {name} < pi/2, got {getattr(self, name)}")
        if not 0 <= self.slip_max_rad < math.pi / 2:
            raise InvalidInputError(f"Assumptions: expected 0 <= slip_max_rad < pi/2, got {self.slip_max_rad}")
        for name in ("lane_tolerance_m", "position_error_m", "heading_error_rad", "speed_error_mps",
                     "lane_visibility_margin_m", "heading_gain_per_s", "lateral_gain_per_s", "heading_ref_max_rad",
                     "reverse_speed_max_mps", "chain_gap_max_m", "impact_push_s"):
            if getattr(self, name) < 0:
                raise InvalidInputError(f"Assumptions: expected {name} >= 0, got {getattr(self, name)}")

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> Assumptions:
        known = {f.name for f in fields(cls)}
        unknown = set(d) - known
        if unknown:
            raise UnknownOptionError(
                f"Assumptions.from_dict: unknown keys {sorted(unknown)}; expected some of {sorted(known)}"
            )
        return cls(**d)

    def bounds_for(self, y_band: tuple[float, float] | None, changing_lanes: bool, length_m: float, width_m: float,
                   *, crashed: bool = False, lane_width_m: float = LANE_WIDTH_M) -> OtherVehicleBounds:
        """The reach-level bounds for one vehicle with centre band ``y_band``: the heading
        bound of a lane-keeping or a lane-changing vehicle, the slip of highway-env's
        ``steering_control`` (the largest lateral offset it steers against: the lane
        tolerance, or a lane width more while changing), the impact push, and the crashed
        model (``a = -v``) for a vehicle that is crashed now."""
        h = self.lane_change_heading_max_rad if changing_lanes else self.heading_max_rad
        # the direction of motion: a lane-keeping vehicle (within the tolerance of its lane) may
        # start a change (MOBIL) toward a lane centre one lane width away; a changing one, once
        # past the midline, may decide again: at most 1.5 lane widths
        offset = self.position_error_m + (
            1.5 * lane_width_m if changing_lanes else lane_width_m + self.lane_tolerance_m
        )
        return OtherVehicleBounds(
            slip_max_rad=self.slip_max_rad,
            heading_gain_per_s=self.heading_gain_per_s,
            lateral_gain_per_s=self.lateral_gain_per_s,
            heading_ref_max_rad=self.heading_ref_max_rad,
            lateral_offset_max_m=offset,
            crashed=crashed,
            heading_from_steering=True,  # the push is the chain's (rta.spec.prediction), once per link
            accel_min_mps2=self.accel_min_mps2,
            accel_max_mps2=self.accel_max_mps2,
            speed_min_mps=self.speed_min_mps,
            speed_max_mps=self.speed_max_mps,
            heading_max_rad=h,
            y_min_m=None if y_band is None else y_band[0],
            y_max_m=None if y_band is None else y_band[1],
            length_m=length_m,
            width_m=width_m,
        )
