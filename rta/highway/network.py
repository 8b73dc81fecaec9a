"""Reading a highway-env environment's road network (for :class:`rta.road_network.NetworkRoad`)."""

from __future__ import annotations

from typing import Any

from reach.errors import InvalidInputError

__all__ = ["road_network"]


def road_network(env: Any, *, where: str = "road_network") -> Any:
    """The highway-env ``RoadNetwork`` of a reset environment (``where`` names the caller in the
    error)."""
    network = getattr(getattr(getattr(env, "unwrapped", env), "road", None), "network", None)
    if network is None:
        raise InvalidInputError(f"{where}: expected a reset highway-env environment (with .road.network), got "
                                f"{type(env).__name__}")
    return network
