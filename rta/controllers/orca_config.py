"""The parameters of ORCA-Drive (:mod:`rta.controllers.orca_drive`), apart so that its geometry
(:mod:`rta.controllers.orca_geometry`) reads them without importing the controller."""

from __future__ import annotations

from dataclasses import dataclass, field

from rta.constants import LANE_WIDTH_M, POLICY_PERIOD_S, SUBSTEPS_PER_PERIOD
from rta.controllers.base import ActuatorLimits
from rta.spec.assumptions import Assumptions

__all__ = ["OrcaDriveConfig"]


@dataclass(frozen=True)
class OrcaDriveConfig:
    """Parameters of ORCA-Drive (Table II where it gives them)."""

    tau_s: float = 2.0
    period_s: float = POLICY_PERIOD_S
    substeps: int = SUBSTEPS_PER_PERIOD  # simulation sub-steps per period (highway-env: 10 Hz / 2 Hz)
    speed_min_mps: float = 0.0
    speed_max_mps: float = 20.0
    v_target_mps: float = 20.0
    target_lane: int | None = 1
    lanes: int = 3
    lane_width_m: float = LANE_WIDTH_M
    length_m: float = 5.0
    width_m: float = 2.0
    clearance_m: float = 0.6
    heading_max_rad: float = 0.25
    lateral_gain_per_s: float = 0.6
    lateral_speed_max_mps: float = 2.5
    road_margin_m: float = 0.3
    lateral_band_lane_keeping_mps: float = 0.3
    lateral_band_changing_mps: float = 2.0
    w_orca: float = 0.7
    w_current: float = 0.3
    fallback_samples: int = 15
    range_m: float = 90.0
    merge_drop_mps: float = 3.0
    pre_target_margin_mps: float = 8.0
    post_target_margin_mps: float = 0.5
    actuators: ActuatorLimits = field(default_factory=ActuatorLimits)
    assumptions: Assumptions = field(default_factory=Assumptions)
