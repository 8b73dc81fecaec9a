"""Measurement errors and other-vehicle behaviours inside a declared assumption model, installed
into highway-env's own vehicles (the one place outside the adapter that touches them)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from rta.world import VehicleState, WorldState

__all__ = ["Disturbance"]


@dataclass(frozen=True)
class Disturbance:
    """Measurement errors and other-vehicle behaviour inside an assumption model.

    Attributes:
        position_error_m, heading_error_rad, speed_error_mps: amplitudes of the uniform,
            seeded measurement error added to every vehicle's measured state (at most the
            assumptions' ``*_error`` bounds, which the monitor's world set covers).
        brake_rank: the other vehicle (by distance to the ego at t = 0; ``None``: none) that
            brakes hard from ``brake_start_step`` for ``brake_steps`` policy steps at
            ``brake_accel_mps2`` (clipped to the assumptions' acceleration bounds; a positive
            value makes it accelerate instead — the worst case of a follower).
        jitter_mps2: every other vehicle's IDM acceleration plus uniform noise in
            ``±jitter``, clipped to the assumptions' acceleration bounds; never reversing.
        seed: the noise seed.
    """

    position_error_m: float = 0.0
    heading_error_rad: float = 0.0
    speed_error_mps: float = 0.0
    brake_rank: int | None = None
    brake_start_step: int = 0
    brake_steps: int = 0
    brake_accel_mps2: float = -6.0
    jitter_mps2: float = 0.0
    seed: int = 0

    def to_dict(self) -> dict[str, Any]:
        from dataclasses import asdict

        return asdict(self)

    def assumptions(self) -> Any:
        """The tightest :class:`~rta.spec.Assumptions` (highway-env's IDM defaults otherwise)
        whose measurement-error bounds cover this disturbance."""
        from rta.spec import Assumptions

        return Assumptions(position_error_m=self.position_error_m, heading_error_rad=self.heading_error_rad,
                           speed_error_mps=self.speed_error_mps)

    def measure(self, world: WorldState, step: int) -> WorldState:
        """The measured world: every vehicle's state plus the seeded error of ``step``."""
        if self.position_error_m == self.heading_error_rad == self.speed_error_mps == 0.0:
            return world
        rng = np.random.default_rng([self.seed, 1, step])
        r = np.array([self.position_error_m, self.position_error_m, self.heading_error_rad, self.speed_error_mps])

        def noisy(v: VehicleState) -> VehicleState:
            e = rng.uniform(-1.0, 1.0, size=4) * r
            return VehicleState(v.x_m + e[0], v.y_m + e[1], v.heading_rad + e[2], max(v.speed_mps + e[3], 0.0),
                                v.length_m, v.width_m, v.lane, v.crashed)

        return WorldState(noisy(world.ego), tuple(noisy(o) for o in world.others), world.time_s)

    def install(self, env: Any, assumptions: Any) -> None:
        """Make the other vehicles of ``env`` behave as this disturbance says (wraps their
        ``act``); their accelerations stay inside ``assumptions``."""
        base = env.unwrapped
        if self.brake_rank is None and self.jitter_mps2 == 0.0:
            return
        ego = base.vehicle
        others = [v for v in base.road.vehicles if v is not ego]
        order = sorted(range(len(others)), key=lambda i: float(np.linalg.norm(others[i].position - ego.position)))
        braker = order[self.brake_rank] if self.brake_rank is not None and self.brake_rank < len(order) else None
        freq = float(base.config["simulation_frequency"])
        per = int(base.config["simulation_frequency"] // base.config["policy_frequency"])
        lo, hi = float(assumptions.accel_min_mps2), float(assumptions.accel_max_mps2)
        dist = self

        def wrap(i: int, v: Any) -> None:
            orig = v.act

            def act(action: Any = None) -> None:
                orig(action)
                if not isinstance(v.action, dict) or "acceleration" not in v.action:
                    return
                frame = int(base.steps)
                acc = float(v.action["acceleration"])
                if dist.jitter_mps2 > 0:
                    acc += float(np.random.default_rng([dist.seed, 2, i, frame]).uniform(-1.0, 1.0)) * dist.jitter_mps2
                if (
                    i == braker
                    and dist.brake_start_step * per <= frame < (dist.brake_start_step + dist.brake_steps) * per
                ):
                    acc = dist.brake_accel_mps2
                acc = min(max(acc, lo), hi)
                v.action["acceleration"] = max(acc, -float(v.speed) * freq)  # never reversing

            v.act = act

        for i, v in enumerate(others):
            wrap(i, v)
