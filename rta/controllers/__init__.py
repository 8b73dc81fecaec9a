"""Controllers: the ORCA-Drive baseline (BC), constant 'dummy' ACs, and the shared interface."""

from rta.controllers.base import DUMMY_AGGRESSIVE, DUMMY_SLOW, ActuatorLimits, ConstantController, Controller
from rta.controllers.orca_drive import OrcaDecision, OrcaDrive, OrcaDriveConfig

__all__ = [
    "Controller",
    "ActuatorLimits",
    "ConstantController",
    "DUMMY_SLOW",
    "DUMMY_AGGRESSIVE",
    "OrcaDrive",
    "OrcaDriveConfig",
    "OrcaDecision",
]
