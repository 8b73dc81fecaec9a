"""Reading highway-env: the full world state (every vehicle on the road)."""

from __future__ import annotations

from typing import Any

from reach.errors import InvalidInputError
from rta.world import VehicleState, WorldState

__all__ = ["world_from_env", "vehicle_state", "check_continuous_action"]


def vehicle_state(v: Any) -> VehicleState:
    lane = -1
    li = getattr(v, "lane_index", None)
    if isinstance(li, tuple) and len(li) == 3:
        lane = int(li[2])
    return VehicleState(
        x_m=float(v.position[0]),
        y_m=float(v.position[1]),
        heading_rad=float(v.heading),
        speed_mps=float(v.speed),
        length_m=float(v.LENGTH),
        width_m=float(v.WIDTH),
        lane=lane,
        crashed=bool(getattr(v, "crashed", False)),
    )


def world_from_env(env: Any) -> WorldState:
    """The ego (``env.unwrapped.vehicle``) and every other vehicle of ``env.unwrapped.road``."""
    base = getattr(env, "unwrapped", env)
    road = getattr(base, "road", None)
    ego = getattr(base, "vehicle", None)
    if road is None or ego is None:
        raise InvalidInputError(
            f"world_from_env: expected a reset highway-env environment (with .road and .vehicle), got {type(env).__name__}"
        )
    others = tuple(vehicle_state(v) for v in road.vehicles if v is not ego)
    return WorldState(ego=vehicle_state(ego), others=others, time_s=float(getattr(base, "time", 0.0)))


def check_continuous_action(env: Any) -> None:
    """Raise unless ``env`` uses highway-env's ContinuousAction with both axes."""
    from highway_env.envs.common.action import ContinuousAction

    base = getattr(env, "unwrapped", env)
    at = getattr(base, "action_type", None)
    if not isinstance(at, ContinuousAction) or type(at) is not ContinuousAction or not (at.longitudinal and at.lateral):
        raise InvalidInputError(
            f"expected a highway-env environment with ContinuousAction (longitudinal and lateral), got {type(at).__name__}"
        )
