"""highway-env's own IDM/MOBIL driver as the ego (the row a user would pick instead of a
learned policy).

``IdmMobil.attach(env)`` replaces the ego of a highway-env environment by an ``IDMVehicle``
built from it (``IDMVehicle.create_from``, desired speed Table II's V_target = 20 m/s, the
ego's speed limits kept): from then on the ego drives as highway-env drives its other
vehicles, at the *simulation* frequency (MOBIL picks the lane, IDM the acceleration,
``steering_control`` the steering), and the action passed to ``env.step`` is ignored.
``command(world)`` reports the driver's last action (for the records); it does not drive.
"""

from __future__ import annotations

from typing import Any

from reach import Interval
from rta.controllers.base import ActuatorLimits
from rta.world import WorldSet, WorldState

__all__ = ["IdmMobil"]


class IdmMobil:
    """highway-env's IDM/MOBIL driver as the ego; see the module docstring."""

    name = "idm-mobil"
    drives_env = True

    def __init__(self, target_speed_mps: float = 20.0, limits: ActuatorLimits | None = None) -> None:
        self.target_speed_mps = float(target_speed_mps)
        self.limits = limits or ActuatorLimits()
        self._vehicle: Any = None

    def reset(self) -> None:
        self._vehicle = None

    def attach(self, env: Any) -> None:
        from highway_env.vehicle.behavior import IDMVehicle

        base = env.unwrapped
        ego = base.vehicle
        idm = IDMVehicle(base.road, ego.position.copy(), ego.heading, ego.speed, target_speed=self.target_speed_mps)
        idm.MIN_SPEED, idm.MAX_SPEED = getattr(ego, "MIN_SPEED", 0.0), getattr(ego, "MAX_SPEED", 40.0)
        base.road.vehicles[base.road.vehicles.index(ego)] = idm
        base.controlled_vehicles = [idm]
        base.action_type.controlled_vehicle = idm
        self._vehicle = idm

    def command(self, world: WorldState) -> tuple[float, float]:
        if self._vehicle is None:
            raise RuntimeError("IdmMobil: attach(env) first; it drives the ego inside highway-env")
        act = self._vehicle.action or {}
        return float(act.get("acceleration", 0.0)), float(act.get("steering", 0.0))

    def command_set(self, world_set: WorldSet) -> Interval:
        """A black box: the actuator box (sound only as far as its commands stay inside)."""
        return self.limits.box()
