"""One home for the plant and scenario constants of Table II, read by the scenario, the spec,
ORCA-Drive, the backup, the evaluation and the training (units in every name)."""

from __future__ import annotations

import math

__all__ = ["POLICY_PERIOD_S", "POLICY_FREQUENCY_HZ", "SIMULATION_FREQUENCY_HZ", "LANE_WIDTH_M", "LANES",
           "VEHICLE_LENGTH_M", "VEHICLE_WIDTH_M", "ACCEL_MIN_MPS2", "ACCEL_MAX_MPS2", "STEERING_MAX_RAD",
           "EGO_SPEED_RANGE_MPS", "TARGET_LANE", "SUBSTEPS_PER_PERIOD"]

POLICY_FREQUENCY_HZ = 2  #: Table II: a decision every 0.5 s
POLICY_PERIOD_S = 1.0 / POLICY_FREQUENCY_HZ  #: Δt
SIMULATION_FREQUENCY_HZ = 10  #: highway-env's sub-steps: 5 per period
#: Simulation sub-steps per policy period (10 Hz / 2 Hz): the Euler steps of highway-env's
#: vehicles within one decision, which the distances of the stopping rules charge.
SUBSTEPS_PER_PERIOD = SIMULATION_FREQUENCY_HZ // POLICY_FREQUENCY_HZ
LANE_WIDTH_M = 4.0  #: highway-env's StraightLane default
LANES = 3
VEHICLE_LENGTH_M = 5.0  #: highway-env's Vehicle.LENGTH
VEHICLE_WIDTH_M = 2.0  #: highway-env's Vehicle.WIDTH
ACCEL_MIN_MPS2 = -5.0  #: Table II's actuator box
ACCEL_MAX_MPS2 = 5.0
STEERING_MAX_RAD = math.pi / 6
EGO_SPEED_RANGE_MPS = (0.0, 20.0)  #: ContinuousAction's speed_range in the scenario
TARGET_LANE = 1
