"""highway-env's meta-actions as continuous commands: what its ``MDPVehicle`` would apply.

An agent trained with highway-env's ``DiscreteMetaAction`` (``LANE_LEFT``, ``IDLE``,
``LANE_RIGHT``, ``FASTER``, ``SLOWER``, numbered 0-4 as ``DiscreteMetaAction.ACTIONS_ALL``
numbers them) chooses a target lane and a target speed; highway-env's ``MDPVehicle`` turns them
into a steering angle and an acceleration with its low-level controllers. The shield's ego is a
``ContinuousAction`` vehicle, so :class:`MetaActionController` computes that command here, from
the ego's state and the road, as highway-env computes it (``highway_env/vehicle/controller.py``
read and written again, not called):

* **bookkeeping** (``MDPVehicle.__init__`` / ``act``, ``ControlledVehicle.act``): a target lane
  index that persists across decisions (first the ego's lane), and a target speed on the grid
  ``target_speeds`` (default ``MDPVehicle.DEFAULT_TARGET_SPEEDS``, 20, 25, 30 m/s), first the grid
  speed nearest the ego's (``speed_to_index``). ``FASTER`` / ``SLOWER`` set the target speed to
  the grid speed one above / below the one nearest the ego's *current* speed (clipped to the
  grid); ``LANE_LEFT`` / ``LANE_RIGHT`` move the target lane to lane id −1 / +1 of the target
  lane's road, clipped to the road's lanes, and only if that lane is reachable from the ego's
  position (``AbstractLane.is_reachable_from``: not forbidden, lateral offset ≤ 2 widths,
  longitudinally on it); at the end of the target lane it is replaced by the next one
  (``follow_road``, ``RoadNetwork.next_lane``).
* **steering** (``ControlledVehicle.steering_control``): a lateral P controller on the offset
  from the target lane's centre (``KP_LATERAL``) gives a lateral speed, turned into a heading
  offset (``arcsin``, clipped to ±π/4) on the lane's heading ``TAU_PURSUIT`` ahead; a heading P
  controller (``KP_HEADING``) gives a yaw rate, turned into a steering angle through the
  bicycle's slip angle (``LENGTH / 2``), clipped to ±``MAX_STEERING_ANGLE``.
* **acceleration** (``ControlledVehicle.speed_control``): ``KP_A * (target_speed - speed)``.

The gains are read from highway-env's ``MDPVehicle`` class (the class ``DiscreteMetaAction``
drives), the length from the ego. Two differences from highway-env's own meta-action ego, both
because the monitor certifies one command in the actuator box per period:

* the command is **clipped into the shield's actuator box** (:class:`~rta.controllers.base.ActuatorLimits`
  read from the environment's ContinuousAction): ``MDPVehicle`` applies e.g. 8.3 m/s² for a
  5 m/s speed step, which a ContinuousAction ego cannot, and the monitor reports a proposal
  outside the box as a fault, so the clip is the box's (as ContinuousAction's ``clip`` does).
  :meth:`MetaActionController.raw_command` gives the command before it;
* the command is computed at the decision's state and **held for the period**, as every
  ContinuousAction command is; highway-env's ``MDPVehicle`` recomputes it at every simulation
  sub-step toward the same targets.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from reach.errors import InvalidInputError
from rta.controllers.base import ActuatorLimits
from rta.decision import Proposal

__all__ = ["META_ACTIONS", "META_ACTION_INDEX", "MetaGains", "MetaActionController"]

#: the meta-actions by index, as ``DiscreteMetaAction.ACTIONS_ALL`` numbers them
META_ACTIONS: dict[int, str] = {0: "LANE_LEFT", 1: "IDLE", 2: "LANE_RIGHT", 3: "FASTER", 4: "SLOWER"}
#: the index of each meta-action's name
META_ACTION_INDEX: dict[str, int] = {v: k for k, v in META_ACTIONS.items()}


def _not_zero(x: float, eps: float = 1e-2) -> float:
    """highway-env's ``utils.not_zero``: ``x``, or ``±eps`` where ``|x| <= eps``."""
    if abs(x) > eps:
        return x
    return eps if x >= 0 else -eps


def _wrap_to_pi(x: float) -> float:
    """highway-env's ``utils.wrap_to_pi``."""
    return ((x + np.pi) % (2 * np.pi)) - np.pi


@dataclass(frozen=True)
class MetaGains:
    """The low-level controllers' gains (``ControlledVehicle``'s class constants)."""

    tau_pursuit_s: float
    kp_lateral: float
    kp_heading: float
    kp_a: float
    max_steering_rad: float

    @classmethod
    def highway_env(cls) -> "MetaGains":
        """The gains of highway-env's ``MDPVehicle`` (the class ``DiscreteMetaAction`` drives), as installed."""
        from highway_env.vehicle.controller import MDPVehicle

        return cls(float(MDPVehicle.TAU_PURSUIT), float(MDPVehicle.KP_LATERAL), float(MDPVehicle.KP_HEADING),
                   float(MDPVehicle.KP_A), float(MDPVehicle.MAX_STEERING_ANGLE))


def _target_speeds(target_speeds: Any) -> np.ndarray:
    if target_speeds is None:
        from highway_env.vehicle.controller import MDPVehicle

        target_speeds = MDPVehicle.DEFAULT_TARGET_SPEEDS
    try:
        ts = np.array(target_speeds, dtype=float).reshape(-1)
    except (TypeError, ValueError):
        raise InvalidInputError(
            f"MetaActionController: expected target_speeds 2 or more increasing finite speeds (m/s), got "
            f"{target_speeds!r}"
        ) from None
    if ts.size < 2 or not np.all(np.isfinite(ts)) or not np.all(np.diff(ts) > 0):
        raise InvalidInputError(
            "MetaActionController: expected target_speeds 2 or more increasing finite speeds (m/s), got "
            f"{ts.tolist()!r}"
        )
    return ts


class MetaActionController:
    """Meta-action -> the continuous command highway-env's ``MDPVehicle`` would apply at this
    state (module docstring), clipped into ``limits``; the target lane and target speed persist
    across calls until :meth:`reset`.

    ``command(vehicle, network, action)``: ``vehicle`` is highway-env's ego (its ``position``,
    ``heading``, ``speed``, ``lane_index``, ``LENGTH`` are read), ``network`` the road's
    ``RoadNetwork``, ``action`` an index 0-4 or a name of :data:`META_ACTIONS`.
    """

    def __init__(self, limits: ActuatorLimits, target_speeds: Any = None, gains: MetaGains | None = None) -> None:
        self.limits = limits
        self.target_speeds = _target_speeds(target_speeds)
        self.gains = gains if gains is not None else MetaGains.highway_env()
        #: the lane followed (``None`` until the first decision after a reset: then the ego's lane)
        self.target_lane_index: tuple | None = None
        self.speed_index: int | None = None
        self.target_speed: float | None = None

    def reset(self) -> None:
        """Forget the targets: the next decision starts them from the ego's lane and speed, as
        highway-env's ``MDPVehicle`` starts (``target_lane_index = lane_index``, the grid speed
        nearest its speed)."""
        self.target_lane_index = None
        self.speed_index = None
        self.target_speed = None

    # -- what came ---------------------------------------------------------------------------

    @staticmethod
    def parse(action: Any) -> tuple[str | None, str | None]:
        """``(name, None)`` for a meta-action (an integer 0-4, numpy's included, or a name of
        :data:`META_ACTIONS`), else ``(None, fault)`` naming what came."""
        want = "expected a meta-action: an integer 0-4 (" + ", ".join(f"{k} {v}" for k, v in META_ACTIONS.items()) + ")"
        if isinstance(action, str):
            if action in META_ACTION_INDEX:
                return action, None
            return None, f"agent meta-action {action!r}: {want} or one of these names"
        a = action
        if isinstance(a, np.ndarray):
            if a.size != 1:
                return None, f"agent meta-action {a.tolist()!r}: {want}, got {a.size} values"
            a = a.reshape(-1)[0]
        if isinstance(a, (bool, np.bool_)) or not isinstance(a, (int, np.integer)):
            return None, f"agent meta-action {action!r}: {want}, got {type(a).__name__}"
        if int(a) not in META_ACTIONS:
            return None, f"agent meta-action {int(a)}: {want}, out of range"
        return META_ACTIONS[int(a)], None

    # -- highway-env's bookkeeping and controllers, at this state ----------------------------

    def speed_to_index(self, speed: float) -> int:
        """``MDPVehicle.speed_to_index``: the grid index nearest ``speed`` (a uniform grid assumed, as there)."""
        ts = self.target_speeds
        x = (speed - ts[0]) / (ts[-1] - ts[0])
        return int(np.clip(np.round(x * (ts.size - 1)), 0, ts.size - 1))

    def _start(self, vehicle: Any) -> None:
        if self.target_lane_index is None:
            self.target_lane_index = tuple(vehicle.lane_index)
        if self.speed_index is None:
            self.speed_index = self.speed_to_index(float(vehicle.speed))
            self.target_speed = float(self.target_speeds[self.speed_index])

    def _update_targets(self, vehicle: Any, network: Any, name: str) -> None:
        """``MDPVehicle.act(name)``'s changes of the target speed and the target lane."""
        position = np.asarray(vehicle.position, dtype=float)
        if name in ("FASTER", "SLOWER"):
            step = 1 if name == "FASTER" else -1
            idx = self.speed_to_index(float(vehicle.speed)) + step
            self.speed_index = int(np.clip(idx, 0, self.target_speeds.size - 1))
            self.target_speed = float(self.target_speeds[self.speed_index])
        # ControlledVehicle.follow_road: at the end of the target lane, the next lane
        if network.get_lane(self.target_lane_index).after_end(position):
            self.target_lane_index = tuple(network.next_lane(self.target_lane_index, route=None, position=position))
        if name in ("LANE_LEFT", "LANE_RIGHT"):
            _from, _to, _id = self.target_lane_index
            want = _id - 1 if name == "LANE_LEFT" else _id + 1
            # the side lane, where the road has it (ControlledVehicle clips the id to the road's
            # lanes: at the edge the target stays), and only if reachable from the ego's position
            side = [lane for lane in network.side_lanes(self.target_lane_index) if lane[2] == want]
            if side and network.get_lane(side[0]).is_reachable_from(position):
                self.target_lane_index = (_from, _to, int(want))

    def steering(self, vehicle: Any, network: Any) -> float:
        """``ControlledVehicle.steering_control(target_lane_index)``, its clip included."""
        g = self.gains
        position = np.asarray(vehicle.position, dtype=float)
        speed, heading, length = float(vehicle.speed), float(vehicle.heading), float(vehicle.LENGTH)
        lane = network.get_lane(self.target_lane_index)
        lane_coords = lane.local_coordinates(position)
        lane_future_heading = lane.heading_at(lane_coords[0] + speed * g.tau_pursuit_s)
        lateral_speed_command = -g.kp_lateral * lane_coords[1]  # lateral position control
        heading_command = np.arcsin(np.clip(lateral_speed_command / _not_zero(speed), -1, 1))
        heading_ref = lane_future_heading + np.clip(heading_command, -np.pi / 4, np.pi / 4)
        heading_rate_command = g.kp_heading * _wrap_to_pi(heading_ref - heading)  # heading control
        slip_angle = np.arcsin(np.clip(length / 2 / _not_zero(speed) * heading_rate_command, -1, 1))
        steering_angle = np.arctan(2 * np.tan(slip_angle))
        return float(np.clip(steering_angle, -g.max_steering_rad, g.max_steering_rad))

    def acceleration(self, vehicle: Any) -> float:
        """``ControlledVehicle.speed_control(target_speed)``."""
        return float(self.gains.kp_a * (self.target_speed - float(vehicle.speed)))

    def raw_command(self, vehicle: Any, network: Any, action: Any) -> tuple[float, float]:
        """``(accel_mps2, steering_rad)`` as ``MDPVehicle.act(action)`` sets its ``action`` (before
        the actuator box's clip); the targets are updated. A bad ``action`` raises
        :class:`InvalidInputError` naming it (and changes nothing)."""
        name, fault = self.parse(action)
        if fault is not None:
            raise InvalidInputError(f"MetaActionController: {fault}")
        self._start(vehicle)
        self._update_targets(vehicle, network, name)
        return self.acceleration(vehicle), self.steering(vehicle, network)

    def command(self, vehicle: Any, network: Any, action: Any) -> tuple[float, float]:
        """:meth:`raw_command` clipped into the actuator box (the module docstring says why)."""
        a, s = self.raw_command(vehicle, network, action)
        lim = self.limits
        return (float(np.clip(a, lim.accel_min_mps2, lim.accel_max_mps2)),
                float(np.clip(s, -lim.steering_max_rad, lim.steering_max_rad)))

    def proposal(self, vehicle: Any, network: Any, action: Any) -> Proposal:
        """The meta-action as the monitor's :class:`~rta.decision.Proposal`: its command, or a
        fault naming what came (the targets then unchanged). Never raises for a bad action."""
        _, fault = self.parse(action)
        if fault is not None:
            return Proposal(None, fault)
        return Proposal(self.command(vehicle, network, action))

    def state(self) -> dict[str, Any]:
        """The targets as plain data (``info["rta"]["meta_action"]``)."""
        lane = None if self.target_lane_index is None else [self.target_lane_index[0], self.target_lane_index[1],
                                                            int(self.target_lane_index[2])]
        return {"target_lane_index": lane, "target_speed": self.target_speed}
