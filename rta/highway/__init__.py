"""The highway-env adapter: the only package of the project that imports highway_env."""

from rta.highway.adapter import check_continuous_action, world_from_env
from rta.highway.scenario import TABLE2_CONFIG, TableIIHighwayEnv, env_from_world, make_env
from rta.highway.shield import SimplexShield

__all__ = ["make_env", "env_from_world", "TableIIHighwayEnv", "TABLE2_CONFIG", "world_from_env", "check_continuous_action", "SimplexShield"]
