"""highway-env's kinematic bicycle: parameters and a point simulator."""

from reach.bicycle.params import BicycleParams
from reach.bicycle.simulate import bicycle_euler_step, bicycle_ode_rhs, simulate_bicycle

__all__ = ["BicycleParams", "bicycle_euler_step", "bicycle_ode_rhs", "simulate_bicycle"]
