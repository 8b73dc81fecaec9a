"""Shared test configuration: hypothesis profiles, and a fixture that restores highway-env's vehicle classes.

* ``ci`` (default): derandomized, a small example budget, no deadline (CI machines are slow
  and shared).
* ``slow``: many more examples; selected with ``HYPOTHESIS_PROFILE=slow``.
"""

import os

import pytest

from hypothesis import HealthCheck, settings

settings.register_profile(
    "ci",
    max_examples=12,
    derandomize=True,
    deadline=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large],
    print_blob=True,
)
settings.register_profile(
    "slow",
    max_examples=300,
    deadline=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large],
    print_blob=True,
)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "ci"))


def _vehicle_classes():
    from highway_env.vehicle.behavior import IDMVehicle
    from highway_env.vehicle.controller import ControlledVehicle, MDPVehicle
    from highway_env.vehicle.kinematics import Vehicle

    return (IDMVehicle, ControlledVehicle, MDPVehicle, Vehicle)


def _snapshot() -> list[dict]:
    return [dict(vars(c)) for c in _vehicle_classes()]


def _restore(saved: list[dict]) -> None:
    for c, before in zip(_vehicle_classes(), saved):
        for k in [k for k in vars(c) if k not in before]:
            delattr(c, k)
        for k, v in before.items():
            if k not in ("__dict__", "__weakref__", "__doc__") and vars(c).get(k, object()) is not v:
                setattr(c, k, v)


#: highway-env's vehicle classes as the package defines them, before any test ran
_PRISTINE = _snapshot()


@pytest.fixture(autouse=True, scope="module")
def _vehicle_classes_pristine_per_module():
    """A module's fixtures (built before its first test) and its tests start from highway-env's own
    class parameters, whatever an earlier module's fixtures did."""
    _restore(_PRISTINE)
    yield
    _restore(_PRISTINE)


@pytest.fixture(autouse=True)
def vehicle_classes_restored():
    """highway-env's intersection env sets IDMVehicle's class parameters (``DISTANCE_WANTED``,
    ``COMFORT_ACC_MAX``, ``COMFORT_ACC_MIN``) for the whole process: put them back after every
    test (autouse: a test building any highway-env environment leaves the classes as it found them)."""
    saved = _snapshot()
    yield
    _restore(saved)