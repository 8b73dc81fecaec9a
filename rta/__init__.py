"""rta: the world state, the safety specification, the controllers, the highway-env adapter
and the evaluation of the Simplex-Drive runtime-assurance architecture.

Public names (``highway_env`` is imported only when ``make_env`` is first used):

* :func:`make_env` — the Table II scenario (``rta.highway``);
* :class:`WorldState`, :class:`VehicleState`, :class:`WorldSet` — what the monitor reads;
* :class:`Assumptions`, :class:`SafetySpec`, :class:`Verdict` — phi_safe and its premises;
* :class:`OrcaDrive` — the baseline controller (Algorithm 1); :class:`ActuatorLimits`,
  ``DUMMY_SLOW`` / ``DUMMY_AGGRESSIVE`` — the paper's constant ACs;
* :class:`RuntimeMonitor` (``rta.monitor``) and :class:`SimplexShield` (``rta.highway``), on
  first use.
"""

from __future__ import annotations

from typing import Any

from rta.controllers import (
    DUMMY_AGGRESSIVE,
    DUMMY_SLOW,
    ActuatorLimits,
    ConstantController,
    Controller,
    OrcaDrive,
    OrcaDriveConfig,
)
from rta.spec import Assumptions, SafetySpec, Verdict, Violation
from rta.world import VehicleState, WorldSet, WorldState

__all__ = [
    "make_env",
    "WorldState",
    "VehicleState",
    "WorldSet",
    "Assumptions",
    "SafetySpec",
    "Verdict",
    "Violation",
    "OrcaDrive",
    "OrcaDriveConfig",
    "Controller",
    "ActuatorLimits",
    "ConstantController",
    "DUMMY_SLOW",
    "DUMMY_AGGRESSIVE",
    "RuntimeMonitor",
    "SimplexShield",
    "AttentionPPO",
    "MLPPolicy",
]


def __getattr__(name: str) -> Any:
    if name == "make_env":
        from rta.highway.scenario import make_env

        return make_env
    if name == "RuntimeMonitor":
        from rta.monitor import RuntimeMonitor

        return RuntimeMonitor
    if name == "SimplexShield":
        from rta.highway.shield import SimplexShield

        return SimplexShield
    if name == "AttentionPPO":  # torch and stable-baselines3 load only when asked for
        from rta.learning.controller import AttentionPPO

        return AttentionPPO
    if name == "MLPPolicy":
        from rta.learning.mlp_policy import MLPPolicy

        return MLPPolicy
    raise AttributeError(f"module 'rta' has no attribute {name!r}")
