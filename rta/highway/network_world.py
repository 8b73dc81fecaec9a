"""Reading the other vehicles of a highway-env environment for the network prediction
(:mod:`rta.spec.network_prediction`)."""

from __future__ import annotations

from typing import Any

from reach.errors import InvalidInputError
from rta.highway.adapter import _vehicle_id
from rta.spec.network_prediction import NetworkVehicle

__all__ = ["network_vehicle", "network_vehicles"]


def network_vehicle(v: Any, vehicle_id: int = -1) -> NetworkVehicle:
    """One highway-env vehicle: centre, heading, speed, ``LENGTH`` x ``WIDTH``, its ``lane_index``
    (the closest lane, as ``Vehicle.on_state_update`` recomputes it) and ``crashed``."""
    li = getattr(v, "lane_index", None)
    lane = (str(li[0]), str(li[1]), int(li[2])) if isinstance(li, tuple) and len(li) == 3 else None
    return NetworkVehicle(x_m=float(v.position[0]), y_m=float(v.position[1]), heading_rad=float(v.heading),
                          speed_mps=float(v.speed), length_m=float(v.LENGTH), width_m=float(v.WIDTH),
                          lane_index=lane, crashed=bool(getattr(v, "crashed", False)), vehicle_id=vehicle_id)


def network_vehicles(env: Any, *, include_ego: bool = False) -> list[NetworkVehicle]:
    """Every vehicle of ``env.unwrapped.road`` but the ego (``env.unwrapped.vehicle``), with the
    identities of ``rta.highway.adapter`` (the same vehicle keeps its id from step to step)."""
    base = getattr(env, "unwrapped", env)
    road = getattr(base, "road", None)
    if road is None:
        raise InvalidInputError(f"network_vehicles: expected a reset highway-env environment, got {type(env).__name__}")
    ego = getattr(base, "vehicle", None)
    return [network_vehicle(v, _vehicle_id(road, v)) for v in road.vehicles if include_ego or v is not ego]
