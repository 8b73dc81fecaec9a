"""A point simulator of highway-env's kinematic bicycle, to the letter.

It reproduces ``highway_env.vehicle.kinematics.Vehicle.step(dt)`` (same update order, same
floating-point operation order, same ``clip_actions`` speed saturation), so that its
trajectories agree with highway-env's own ``Vehicle`` to rounding (a conformance test checks
1e-9 after 200 policy periods). The only addition is the steering saturation
``|delta| <= params.steering_max_rad``, which highway-env's ``ContinuousAction`` applies
before the vehicle sees the command; for commands inside the actuator box it is a no-op.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from reach._validate import FloatArray, as_matrix, as_vector, check_positive_float, check_positive_int
from reach.bicycle.params import BicycleParams
from reach.errors import InvalidInputError, ShapeError

__all__ = ["bicycle_euler_step", "simulate_bicycle", "bicycle_ode_rhs"]


def bicycle_euler_step(
    state: np.ndarray, accel_mps2: float, steering_rad: float, dt_s: float, params: BicycleParams
) -> tuple[np.ndarray, float]:
    """One ``Vehicle.step(dt)``: returns the next (x_m, y_m, heading_rad, speed_mps) and the
    acceleration *after* ``clip_actions``.

    highway-env's ``clip_actions`` overwrites the vehicle's stored action, so within one
    policy period the clipped acceleration persists: pass the returned acceleration to the
    next sub-step of the same period. No validation (inner loop); use
    :func:`simulate_bicycle` at the boundary.
    """
    x, y, heading, speed = float(state[0]), float(state[1]), float(state[2]), float(state[3])
    delta = min(max(float(steering_rad), -params.steering_max_rad), params.steering_max_rad)
    accel = float(accel_mps2)
    # clip_actions: the speed saturation (Vehicle.clip_actions)
    if speed > params.max_speed_mps:
        accel = min(accel, 1.0 * (params.max_speed_mps - speed))
    elif speed < params.min_speed_mps:
        accel = max(accel, 1.0 * (params.min_speed_mps - speed))
    beta = np.arctan(1 / 2 * np.tan(delta))
    v = speed * np.array([np.cos(heading + beta), np.sin(heading + beta)])
    pos = np.array([x, y]) + v * dt_s
    heading = heading + speed * np.sin(beta) / (params.length_m / 2) * dt_s
    speed = speed + accel * dt_s
    return np.array([pos[0], pos[1], heading, speed]), accel


def simulate_bicycle(
    initial_state: Any,
    inputs: Any,
    *,
    policy_period_s: float = 0.5,
    substeps: int = 5,
    params: BicycleParams | None = None,
) -> FloatArray:
    """Simulate highway-env's bicycle under one held input per policy period.

    Args:
        initial_state: (x_m, y_m, heading_rad, speed_mps).
        inputs: shape ``(periods, 2)``: (accel_mps2, steering_rad) held over each period.
        policy_period_s: the period Δt; each period is ``substeps`` calls of ``step(Δt/substeps)``.
        substeps: simulation steps per period.
        params: the vehicle; default :meth:`BicycleParams.highway_env`.

    Returns:
        shape ``(periods * substeps + 1, 4)``: the state at every sub-step, the initial one first.
    """
    where = "simulate_bicycle"
    s = as_vector(initial_state, where=where, name="initial_state", dim=4)
    U = as_matrix(inputs, where=where, name="inputs")
    if U.ndim != 2 or U.shape[1] != 2:
        if U.shape == (2, 1):
            U = U.T
        else:
            raise ShapeError(f"{where}: expected inputs of shape (periods, 2), got {U.shape}")
    dt_total = check_positive_float(policy_period_s, where=where, name="policy_period_s")
    n = check_positive_int(substeps, where=where, name="substeps")
    p = params if params is not None else BicycleParams.highway_env()
    if not isinstance(p, BicycleParams):
        raise InvalidInputError(f"{where}: expected params a BicycleParams, got {type(p).__name__}")
    dt = dt_total / n
    out = np.empty((U.shape[0] * n + 1, 4))
    out[0] = s
    cur = np.array(s)
    k = 1
    for a, d in U:
        acc = float(a)  # the vehicle's stored action: set once per period, clipped in place
        for _ in range(n):
            cur, acc = bicycle_euler_step(cur, acc, d, dt, p)
            out[k] = cur
            k += 1
    return out


def bicycle_ode_rhs(state: np.ndarray, accel_mps2: float, steering_rad: float, params: BicycleParams) -> np.ndarray:
    """Right-hand side of the continuous bicycle ODE with held input (no speed clamp)::

        x' = v cos(psi + beta), y' = v sin(psi + beta), psi' = v sin(beta) / (L/2), v' = a
    """
    delta = min(max(float(steering_rad), -params.steering_max_rad), params.steering_max_rad)
    beta = np.arctan(0.5 * np.tan(delta))
    v = state[3]
    th = state[2] + beta
    return np.array([v * np.cos(th), v * np.sin(th), v * np.sin(beta) / params.lr_m, accel_mps2])
