"""The interface every controller offers, and the mapping to highway-env's ContinuousAction."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Protocol, runtime_checkable

import numpy as np

from reach import Interval
from reach.errors import InvalidInputError
from rta.constants import ACCEL_MAX_MPS2, ACCEL_MIN_MPS2, STEERING_MAX_RAD
from rta.world import WorldSet, WorldState

__all__ = ["Controller", "Resettable", "DrivesEnv", "Deciding", "Summarising",
           "ActuatorLimits", "ConstantController", "DUMMY_SLOW", "DUMMY_AGGRESSIVE"]


@dataclass(frozen=True)
class ActuatorLimits:
    """The Table II actuator box and ContinuousAction's normalisation to [-1, 1]^2."""

    accel_min_mps2: float = ACCEL_MIN_MPS2
    accel_max_mps2: float = ACCEL_MAX_MPS2
    steering_max_rad: float = STEERING_MAX_RAD

    def box(self) -> Interval:
        """The actuator box over (accel_mps2, steering_rad)."""
        return Interval([self.accel_min_mps2, -self.steering_max_rad], [self.accel_max_mps2, self.steering_max_rad])

    def to_action(self, accel_mps2: float, steering_rad: float) -> np.ndarray:
        """Physical command -> ContinuousAction's normalised action (inverse of ``lmap``)."""
        a = 2 * (accel_mps2 - self.accel_min_mps2) / (self.accel_max_mps2 - self.accel_min_mps2) - 1
        s = steering_rad / self.steering_max_rad
        return np.clip(np.array([a, s], dtype=np.float64), -1.0, 1.0)

    def from_action(self, action: np.ndarray) -> tuple[float, float]:
        """ContinuousAction's ``lmap`` (with ``clip``): normalised action -> physical command."""
        act = np.asarray(action, dtype=float).reshape(-1)
        if act.shape != (2,):
            raise InvalidInputError(f"ActuatorLimits.from_action: expected 2 numbers, got shape {act.shape}")
        a, s = np.clip(act, -1.0, 1.0)
        accel = self.accel_min_mps2 + (a + 1) / 2 * (self.accel_max_mps2 - self.accel_min_mps2)
        return float(accel), float(s * self.steering_max_rad)

    def contains(self, accel_mps2: float, steering_rad: float, tol: float = 1e-9) -> bool:
        return (
            self.accel_min_mps2 - tol <= accel_mps2 <= self.accel_max_mps2 + tol
            and abs(steering_rad) <= self.steering_max_rad + tol
        )


@runtime_checkable
class Controller(Protocol):
    """A controller maps a world state to a command (accel_mps2, steering_rad), and bounds
    soundly the commands it can issue over a set of world states."""

    name: str

    def command(self, world: WorldState) -> tuple[float, float]: ...

    def command_set(self, world_set: WorldSet) -> Interval: ...


@runtime_checkable
class Resettable(Protocol):
    """A controller with state across an episode: ``reset()`` before each episode."""

    def reset(self) -> None: ...


@runtime_checkable
class DrivesEnv(Protocol):
    """A controller that drives the ego inside the environment itself (highway-env's IDM/MOBIL):
    ``attach(env)`` after the environment's reset, where ``drives_env`` is true."""

    drives_env: bool

    def attach(self, env: Any) -> None: ...


@runtime_checkable
class Deciding(Protocol):
    """A controller whose ``decide(world)`` returns a decision with a ``command`` (the monitor's
    :class:`rta.monitor.Decision`, ORCA-Drive's :class:`rta.controllers.OrcaDecision`): the loop
    prefers it to ``command`` (:func:`rta.closed_loop.policy`)."""

    def decide(self, world: WorldState) -> Any: ...


@runtime_checkable
class Summarising(Protocol):
    """A controller that sums up its episode: ``summary()`` with ``bc_active_ratio`` and
    ``switches`` (:class:`rta.simplex.SimplexController`)."""

    def summary(self) -> dict[str, Any]: ...


@dataclass(frozen=True)
class ConstantController:
    """A constant command: the paper's 'dummy' advanced controllers.

    ``dummy-slow``: 0.5 m/s² (the paper's ACCELERATE), straight; ``dummy-aggressive``: 5 m/s²
    (the actuator maximum), straight.
    """

    name: str
    accel_mps2: float
    steering_rad: float = 0.0
    command_set_ignores_world = True  # its bound is the constant itself

    def command(self, world: WorldState) -> tuple[float, float]:
        return (self.accel_mps2, self.steering_rad)

    def command_set(self, world_set: WorldSet) -> Interval:
        """Exact: the single command."""
        return Interval([self.accel_mps2, self.steering_rad], [self.accel_mps2, self.steering_rad])


DUMMY_SLOW = ConstantController("dummy-slow", 0.5)
DUMMY_AGGRESSIVE = ConstantController("dummy-aggressive", 5.0)
