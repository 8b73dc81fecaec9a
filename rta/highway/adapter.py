"""Reading highway-env: the full world state (every vehicle on the road)."""

from __future__ import annotations

import weakref
from typing import Any

import numpy as np

from reach.errors import InvalidInputError
from rta.road import Road
from rta.world import VehicleState, WorldState

__all__ = ["world_from_env", "vehicle_state", "check_continuous_action", "road_from_env"]


#: per road, the identity given to each of its vehicles (in the order first seen; kept while
#: the road lives): the premise check matches the same vehicle from one world to the next
_IDS: weakref.WeakKeyDictionary[Any, tuple[weakref.WeakKeyDictionary[Any, int], list[int]]] = \
    weakref.WeakKeyDictionary()


def _vehicle_id(road: Any, v: Any) -> int:
    try:
        table, counter = _IDS.setdefault(road, (weakref.WeakKeyDictionary(), [0]))
        got = table.get(v)
        if got is None:
            got = table[v] = counter[0]
            counter[0] += 1
        return got
    except TypeError:  # a road or vehicle that cannot be weakly referenced: no identity
        return -1


def vehicle_state(v: Any, vehicle_id: int = -1) -> VehicleState:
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
        vehicle_id=vehicle_id,
    )


def world_from_env(env: Any) -> WorldState:
    """The ego (``env.unwrapped.vehicle``) and every other vehicle of ``env.unwrapped.road``."""
    base = getattr(env, "unwrapped", env)
    road = getattr(base, "road", None)
    ego = getattr(base, "vehicle", None)
    if road is None or ego is None:
        raise InvalidInputError(
            "world_from_env: expected a reset highway-env environment (with .road and .vehicle), got "
            f"{type(env).__name__}"
        )
    others = tuple(vehicle_state(v, _vehicle_id(road, v)) for v in road.vehicles if v is not ego)
    return WorldState(ego=vehicle_state(ego, _vehicle_id(road, ego)), others=others, time_s=float(getattr(base, "time", 0.0)))


def check_continuous_action(env: Any) -> None:
    """Raise unless ``env`` uses highway-env's ContinuousAction with both axes."""
    from highway_env.envs.common.action import ContinuousAction

    base = getattr(env, "unwrapped", env)
    at = getattr(base, "action_type", None)
    if not isinstance(at, ContinuousAction) or type(at) is not ContinuousAction or not (at.longitudinal and at.lateral):
        raise InvalidInputError(
            "expected a highway-env environment with ContinuousAction (longitudinal and lateral), got "
            f"{type(at).__name__}"
        )


def env_config(env: Any) -> dict[str, Any]:
    """highway-env's configuration dict of ``env`` (the scenario's keys included); the dict
    itself, so a caller may set a key before the next reset (e.g. ``vehicles_density``)."""
    return getattr(env, "unwrapped", env).config


def sim_surface(env: Any) -> Any:
    """The viewer's simulation surface of a rendered ``env`` (``None`` before the first frame)."""
    return getattr(getattr(getattr(env, "unwrapped", env), "viewer", None), "sim_surface", None)


def prepare_training_episode(env: Any, *, others_collide: bool = True, ego_speed_mps: float | None = None) -> None:
    """After a reset: optionally switch off the collision checks between the other vehicles
    (the ego's are kept) and set the ego's speed."""
    base = getattr(env, "unwrapped", env)
    if not others_collide:
        for v in base.road.vehicles:
            if v is not base.vehicle:
                v.check_collisions = False
    if ego_speed_mps is not None:
        base.vehicle.speed = float(ego_speed_mps)


def _lane_ends(lane: Any) -> str:
    """Where a lane of any type starts and ends (its centre line at 0 and at its length)."""
    try:
        a = np.round(np.asarray(lane.position(0.0, 0.0), dtype=float), 2).tolist()
        b = np.round(np.asarray(lane.position(float(lane.length), 0.0), dtype=float), 2).tolist()
        return f"from {a} to {b}"
    except Exception:  # a lane type without the usual interface: its type names it
        return "(its ends unreadable)"


def road_from_env(env: Any, *, where: str = "road_from_env") -> Road:
    """The environment's road as a :class:`rta.road.Road`, as phi_safe models it: straight lanes
    along +x of one width, lane ``i``'s centre at ``y = i * width`` (highway-v0's
    ``straight_road_network``); anything else is refused with a typed error naming the lane
    (``where`` names the caller in it)."""
    from highway_env.road.lane import StraightLane

    base = getattr(env, "unwrapped", env)
    graph = base.road.network.graph
    counts, widths = set(), set()
    for _from, tos in graph.items():
        for _to, lanes in tos.items():
            counts.add(len(lanes))
            for i, lane in enumerate(lanes):
                ok = type(lane) is StraightLane
                if ok:
                    w = float(lane.width)
                    widths.add(w)
                    ok = (float(lane.end[0]) > float(lane.start[0]) and abs(float(lane.start[1]) - i * w) < 1e-9
                          and abs(float(lane.end[1]) - i * w) < 1e-9)
                if not ok:
                    raise InvalidInputError(
                        f"{where}: expected a straight road (StraightLane along +x, lane i's centre at y = i * width), "
                        f"got lane {(_from, _to, i)!r}: {type(lane).__name__} {_lane_ends(lane)}"
                    )
    if len(counts) != 1 or len(widths) != 1:
        raise InvalidInputError(
            f"{where}: expected every road segment with the same lanes of one width, got lane counts "
            f"{sorted(counts)} and widths {sorted(widths)}"
        )
    n, w = counts.pop(), widths.pop()
    lanes_count = base.config.get("lanes_count", n)
    if lanes_count != n:
        raise InvalidInputError(f"{where}: expected lanes_count {lanes_count!r} lanes on the road, got {n}")
    return Road(int(n), float(w))
