"""The shield on a network road (:class:`NetworkShield`): a gymnasium wrapper that puts
:class:`rta.network_monitor.NetworkMonitor` between an agent and a ``rta.highway.make(...)``
environment with continuous actions, the plant read from the environment (as
:class:`rta.highway.shield.SimplexShield` reads it) and what it does not model refused."""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from shapely.geometry import Polygon

from reach import BicycleParams
from reach.errors import InvalidInputError, UnknownOptionError
from rta.controllers.base import ActuatorLimits
from rta.highway.adapter import _vehicle_id, check_continuous_action
from rta.highway.network import road_network
from rta.highway.network_world import network_vehicle, network_vehicles
from rta.highway.shield import ExternalProposal, _check_other_vehicles, _plant_frequencies, _same
from rta.network_monitor import NetworkDecision, NetworkMonitor, NetworkWorld
from rta.road_network import NetworkRoad
from rta.spec.network_premises import footprint_corners

__all__ = ["NetworkShield", "network_world_from_env", "MODELLED_ENVS"]

#: the environments whose responsibility rules were measured (docs/roads.md, "phi_safe on any
#: road"): highway-env's class, by module path. The others are refused with the reason.
MODELLED_ENVS = {"highway_env.envs.merge_env.MergeEnv": "merge", "highway_env.envs.roundabout_env.RoundaboutEnv":
                 "roundabout"}
_NOT_MODELLED = {
    "IntersectionEnv": "its RegulatedRoad's priority rule (the ego never yields; lower-priority vehicles do) is "
                       "not measured, and its ego follows a planned turn the backup's chain does not read",
    "ContinuousIntersectionEnv": "its RegulatedRoad's priority rule is not measured",
    "RacetrackEnv": "the responsibility rules are not measured on it, and the backup's flowpipe on its R = 15 m "
                    "arcs does not stand from 20 m/s with measurement-sized start sets",
    "UTurnEnv": "the responsibility rules are not measured on it (its road searches connected lanes)",
    "ExitEnv": "the responsibility rules are not measured on its exit lanes",
    "HighwayEnv": "a straight road: use rta.highway.SimplexShield",
}


def network_world_from_env(env: Any) -> NetworkWorld:
    """The ego, every other vehicle (identities of ``rta.highway.adapter``), the road's static
    objects as polygons (the merge's end of ramp) and the time."""
    base = getattr(env, "unwrapped", env)
    road, ego = getattr(base, "road", None), getattr(base, "vehicle", None)
    if road is None or ego is None:
        raise InvalidInputError(f"network_world_from_env: expected a reset highway-env environment, got "
                                f"{type(env).__name__}")
    obstacles = tuple(Polygon(footprint_corners(float(o.position[0]), float(o.position[1]), float(o.heading),
                                                float(o.LENGTH), float(o.WIDTH))) for o in road.objects)
    return NetworkWorld(network_vehicle(ego, _vehicle_id(road, ego)), tuple(network_vehicles(env)), obstacles,
                        float(getattr(base, "time", 0.0)))


def _check_env(base: Any) -> None:
    """The environment is one whose rules were measured, on a plain ``Road`` without connected-lane
    neighbour search (the follower rule reads highway-env's ``neighbour_vehicles`` on the
    follower's own lane)."""
    from highway_env.road.road import Road

    path = {f"{c.__module__}.{c.__name__}" for c in type(base).__mro__}
    if not path & set(MODELLED_ENVS):
        name = next((c.__name__ for c in type(base).__mro__ if c.__name__ in _NOT_MODELLED), type(base).__name__)
        why = _NOT_MODELLED.get(name, "its road's responsibility rules are not measured")
        raise UnknownOptionError(f"NetworkShield: expected merge-v0 or roundabout-v0 (MergeEnv, RoundaboutEnv), got "
                                 f"{name}: {why}")
    if type(base.road) is not Road:
        raise UnknownOptionError(f"NetworkShield: expected highway-env's Road (no priorities), got "
                                 f"{type(base.road).__name__}")
    if bool(getattr(base.road, "neighbour_vehicles_connected_lanes", False)):
        raise InvalidInputError("NetworkShield: expected neighbour_vehicles_connected_lanes False (the -v0 "
                                "environments; the follower rule is measured with it off), got True")


class NetworkShield(gym.Wrapper):
    """``shield.step(action)`` (``[-1, 1]²``, ContinuousAction's): the monitor certifies the
    agent's action (or, with ``advanced`` and ``step(None)``, the advanced controller's command)
    and applies its decision; ``info["rta"]`` holds the decision (mode, source, reason, the
    applied action, whether it is certified, the guarantee, the premise reports on the world the
    step ended in, the decision time). The road and the plant are read at construction (and the
    road again at each ``reset``); anything the monitor does not model is refused."""

    def __init__(self, env: gym.Env, advanced: Any | None = None, **monitor_kw: Any) -> None:
        super().__init__(env)
        check_continuous_action(env)
        from highway_env.vehicle.kinematics import Vehicle

        base: Any = env.unwrapped
        cfg = base.config
        if getattr(base, "road", None) is None:
            raise InvalidInputError("NetworkShield: expected a reset environment (rta.highway.make(name, seed=...)), "
                                    "got one without a road")
        if cfg.get("manual_control", False):
            raise InvalidInputError("NetworkShield: expected manual_control False, got True")
        _check_env(base)
        self.period_s, self.substeps = _plant_frequencies(cfg)
        at, ego = base.action_type, base.vehicle
        if type(ego) is not Vehicle:
            raise UnknownOptionError("NetworkShield: expected the ego a highway_env.vehicle.kinematics.Vehicle, got "
                                     f"{type(ego).__module__}.{type(ego).__name__}")
        self.limits = ActuatorLimits(float(at.acceleration_range[0]), float(at.acceleration_range[1]),
                                     float(at.steering_range[1]))
        if not (self.limits.accel_min_mps2 < 0.0 < self.limits.accel_max_mps2
                and _same(-at.steering_range[0], at.steering_range[1])):
            raise InvalidInputError("NetworkShield: expected acceleration_range (a_min < 0 < a_max) and a symmetric "
                                    f"steering_range, got {list(at.acceleration_range)!r} and "
                                    f"{list(at.steering_range)!r}")
        _check_other_vehicles(base)
        speed = at.speed_range if at.speed_range else (ego.MIN_SPEED, ego.MAX_SPEED)
        self.params = BicycleParams.highway_env(
            speed_range=(float(speed[0]), float(speed[1])), accel_min_mps2=self.limits.accel_min_mps2,
            accel_max_mps2=self.limits.accel_max_mps2, steering_max_rad=self.limits.steering_max_rad,
            length_m=float(ego.LENGTH), width_m=float(ego.WIDTH))
        self.proposal = ExternalProposal(self.limits, advanced)
        self._advanced, self._monitor_kw = advanced, dict(monitor_kw)
        self.monitor = self._make_monitor()
        self.last_decision: NetworkDecision | None = None

    def _make_monitor(self) -> NetworkMonitor:
        road = NetworkRoad.from_network(road_network(self.env, where="NetworkShield"), where="NetworkShield")
        kw = {"brake_mps2": min(5.0, -self.limits.accel_min_mps2), **self._monitor_kw}
        return NetworkMonitor(road, self.params, self.period_s, self.substeps, advanced=self._advanced, **kw)

    def reset(self, **kwargs: Any) -> tuple[Any, dict]:
        obs, info = self.env.reset(**kwargs)
        _check_env(self.env.unwrapped)
        _check_other_vehicles(self.env.unwrapped)
        self.monitor = self._make_monitor()  # the road is rebuilt at every highway-env reset
        self.last_decision = None
        return obs, dict(info)

    def step(self, action: Any = None) -> tuple[Any, Any, bool, bool, dict]:
        if action is None and self._advanced is None:
            raise InvalidInputError("NetworkShield.step: expected a proposed action in [-1, 1]^2 (no advanced "
                                    "controller was given to drive on step(None))")
        proposal = None if action is None else self.proposal.proposal(action)
        world = network_world_from_env(self.env)
        dec = self.monitor.decide(world, proposal)
        self.last_decision = dec
        applied = self.limits.to_action(*dec.command)
        obs, reward, terminated, truncated, info = self.env.step(applied)
        info = dict(info)
        after = network_world_from_env(self.env)
        seen = self.monitor.observe(after)
        rta = dec.to_dict()
        rta.update(applied_action=np.asarray(applied, float).tolist(), decision_premise_reports=rta["premise_reports"],
                   premise_reports=[v.to_dict() for v in seen],
                   guarantee=dec.guarantee if dec.guarantee == "none" else ("outside" if seen else "holds"))
        info["rta"] = rta
        return obs, reward, terminated, truncated, info
