"""Parameters of highway-env's kinematic bicycle (``highway_env.vehicle.kinematics.Vehicle``)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import Any

from reach.errors import InvalidInputError

__all__ = ["BicycleParams"]


@dataclass(frozen=True)
class BicycleParams:
    """Geometry, speed saturation and actuator limits of the kinematic bicycle.

    Attributes:
        length_m: vehicle length L; the model's rear-axle-to-CoG distance is ``L / 2``
            (highway-env: ``heading += v sin(beta) / (L/2) dt``).
        width_m: vehicle width (footprint only; the dynamics do not use it).
        min_speed_mps, max_speed_mps: highway-env's ``MIN_SPEED`` / ``MAX_SPEED``. The
            simulator's ``clip_actions`` replaces the acceleration ``a`` by
            ``min(a, max_speed - v)`` when ``v > max_speed`` and by ``max(a, min_speed - v)``
            when ``v < min_speed``; a speed exactly at or just under the limit keeps ``a``.
            ``ContinuousAction(speed_range=...)`` overrides both.
        accel_min_mps2, accel_max_mps2: the actuator range of the acceleration input.
        steering_max_rad: the actuator range ``|delta| <= steering_max`` (< pi/2). Steering
            is saturated to it before any ``tan`` is taken.
    """

    length_m: float = 5.0
    width_m: float = 2.0
    min_speed_mps: float = -40.0
    max_speed_mps: float = 40.0
    accel_min_mps2: float = -5.0
    accel_max_mps2: float = 5.0
    steering_max_rad: float = math.pi / 4
    _checked: bool = field(default=True, repr=False, compare=False)

    def __post_init__(self) -> None:
        vals = {
            "length_m": self.length_m,
            "width_m": self.width_m,
            "min_speed_mps": self.min_speed_mps,
            "max_speed_mps": self.max_speed_mps,
            "accel_min_mps2": self.accel_min_mps2,
            "accel_max_mps2": self.accel_max_mps2,
            "steering_max_rad": self.steering_max_rad,
        }
        for name, v in vals.items():
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
                raise InvalidInputError(f"BicycleParams: expected {name} a finite number, got {v!r}")
        if self.length_m <= 0 or self.width_m <= 0:
            raise InvalidInputError(
                f"BicycleParams: expected positive length_m and width_m, got {self.length_m}, {self.width_m}"
            )
        if self.min_speed_mps > self.max_speed_mps:
            raise InvalidInputError(
                "BicycleParams: expected min_speed_mps <= max_speed_mps, got "
                f"{self.min_speed_mps} > {self.max_speed_mps}"
            )
        if self.accel_min_mps2 > self.accel_max_mps2:
            raise InvalidInputError(
                "BicycleParams: expected accel_min_mps2 <= accel_max_mps2, got "
                f"{self.accel_min_mps2} > {self.accel_max_mps2}"
            )
        if not 0 <= self.steering_max_rad < math.pi / 2:
            raise InvalidInputError(
                f"BicycleParams: expected 0 <= steering_max_rad < pi/2, got {self.steering_max_rad}"
            )

    @property
    def lr_m(self) -> float:
        """Distance from the rear axle to the reference point, ``L / 2``."""
        return self.length_m / 2.0

    @classmethod
    def highway_env(
        cls, *, speed_range: tuple[float, float] | None = None, **overrides: Any
    ) -> BicycleParams:
        """highway-env's defaults: ``Vehicle`` (L = 5 m, W = 2 m, speeds in [-40, 40] m/s) and
        ``ContinuousAction`` (acceleration in [-5, 5] m/s^2, steering in [-pi/4, pi/4]).

        Args:
            speed_range: ``ContinuousAction``'s ``speed_range`` config, which replaces
                ``MIN_SPEED`` / ``MAX_SPEED`` of the controlled vehicle.
            overrides: any other field of :class:`BicycleParams`.
        """
        base = cls()
        if speed_range is not None:
            try:
                lo, hi = (float(speed_range[0]), float(speed_range[1]))
            except (TypeError, ValueError, IndexError):
                raise InvalidInputError(
                    f"BicycleParams.highway_env: expected speed_range (min, max), got {speed_range!r}"
                ) from None
            base = replace(base, min_speed_mps=lo, max_speed_mps=hi)
        unknown = set(overrides) - {f for f in cls.__dataclass_fields__ if not f.startswith("_")}
        if unknown:
            raise InvalidInputError(
                f"BicycleParams.highway_env: unknown fields {sorted(unknown)}; expected some of "
                f"{sorted(f for f in cls.__dataclass_fields__ if not f.startswith('_'))}"
            )
        return replace(base, **overrides)

    @classmethod
    def table2(cls, **overrides: Any) -> BicycleParams:
        """The paper's Table II actuator box: acceleration +-5 m/s^2, steering +-pi/6;
        highway-env's vehicle geometry and speed limits otherwise."""
        return cls.highway_env(steering_max_rad=math.pi / 6, **overrides)
