"""World states: the ego and every other vehicle on the road, as the monitor reads them.

The monitor reads the *full* world state, never a policy's truncated observation: highway-env's
Kinematics observation drops vehicles behind the ego, which are the lane-change hazard.

* :class:`VehicleState`: one vehicle (position, heading, speed, footprint, lane, crashed);
* :class:`WorldState`: the ego and the others, immutable;
* :class:`WorldSet`: a set-valued world state (measurement uncertainty): every vehicle's
  state is a box around the measured one.

``rta.highway.world_from_env(env)`` reads a highway-env environment (:mod:`rta.highway` is the
only package that imports highway-env; this module imports nothing of it).
"""

from __future__ import annotations

import functools
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from reach import Interval
from reach.errors import InvalidInputError, NonFiniteError

__all__ = ["VehicleState", "WorldState", "WorldSet"]


def _finite(where: str, **values: float) -> None:
    for name, v in values.items():
        if isinstance(v, bool) or not isinstance(v, (int, float, np.floating, np.integer)):
            raise InvalidInputError(f"{where}: expected {name} a number, got {type(v).__name__}")
        if not math.isfinite(float(v)):
            raise NonFiniteError(f"{where}: expected {name} finite, got {v!r}")


@dataclass(frozen=True)
class VehicleState:
    """One vehicle.

    Attributes:
        x_m, y_m: centre position (highway-env's ``position``).
        heading_rad: heading (0 = along the road, +x).
        speed_mps: speed along the heading.
        length_m, width_m: the footprint rectangle.
        lane: lane index on the straight road (0 = y 0 m; lanes are 4 m apart), or -1 if unknown.
        crashed: highway-env's ``crashed`` flag.
        vehicle_id: the vehicle's identity on its road (the same vehicle keeps it from one
            world to the next; ``rta.highway.world_from_env`` numbers vehicles in the order it
            first sees them), or -1 if unknown. The runtime premise check matches vehicles by it.
    """

    x_m: float
    y_m: float
    heading_rad: float
    speed_mps: float
    length_m: float = 5.0
    width_m: float = 2.0
    lane: int = -1
    crashed: bool = False
    vehicle_id: int = -1

    def __post_init__(self) -> None:
        _finite(
            "VehicleState",
            x_m=self.x_m,
            y_m=self.y_m,
            heading_rad=self.heading_rad,
            speed_mps=self.speed_mps,
            length_m=self.length_m,
            width_m=self.width_m,
        )
        if self.length_m <= 0 or self.width_m <= 0:
            raise InvalidInputError(
                f"VehicleState: expected a positive footprint, got {self.length_m} x {self.width_m}"
            )

    @property
    def state(self) -> np.ndarray:
        """(x_m, y_m, heading_rad, speed_mps)."""
        return np.array([self.x_m, self.y_m, self.heading_rad, self.speed_mps])

    @property
    def velocity(self) -> np.ndarray:
        """(vx, vy) in m/s."""
        return self.speed_mps * np.array([math.cos(self.heading_rad), math.sin(self.heading_rad)])

    def corners(self) -> np.ndarray:
        """The footprint's four corners, shape (4, 2)."""
        q = np.array([[-1, -1], [-1, 1], [1, 1], [1, -1]]) * [self.length_m / 2, self.width_m / 2]
        c, s = math.cos(self.heading_rad), math.sin(self.heading_rad)
        return q @ np.array([[c, s], [-s, c]]) + [self.x_m, self.y_m]

    def gap_m(self, other: VehicleState) -> float:
        """Exact distance between the two footprints (0 if they intersect)."""
        from shapely.geometry import Polygon

        return float(Polygon(self.corners()).distance(Polygon(other.corners())))

    @classmethod
    def from_state(cls, state: Sequence[float], **kw: Any) -> VehicleState:
        """From (x_m, y_m, heading_rad, speed_mps)."""
        if len(state) != 4:
            raise InvalidInputError(f"VehicleState.from_state: expected 4 numbers, got {len(state)}")
        return cls(float(state[0]), float(state[1]), float(state[2]), float(state[3]), **kw)


@dataclass(frozen=True)
class WorldState:
    """The ego and every other vehicle on the road, at one instant.

    Attributes:
        ego: the controlled vehicle.
        others: every other vehicle (rear ones included), as a tuple.
        time_s: the simulation time.
    """

    ego: VehicleState
    others: tuple[VehicleState, ...] = field(default_factory=tuple)
    time_s: float = 0.0

    def __post_init__(self) -> None:
        if not isinstance(self.ego, VehicleState):
            raise InvalidInputError(f"WorldState: expected ego a VehicleState, got {type(self.ego).__name__}")
        if not isinstance(self.others, tuple):
            object.__setattr__(self, "others", tuple(self.others))
        for i, o in enumerate(self.others):
            if not isinstance(o, VehicleState):
                raise InvalidInputError(
                    f"WorldState: expected others[{i}] a VehicleState, got {type(o).__name__}"
                )
        _finite("WorldState", time_s=self.time_s)

    def with_ego(self, ego: VehicleState) -> WorldState:
        return WorldState(ego=ego, others=self.others, time_s=self.time_s)

    def nearest_others(self, k: int) -> tuple[VehicleState, ...]:
        """The ``k`` other vehicles nearest to the ego (centre distance)."""
        d = [math.hypot(o.x_m - self.ego.x_m, o.y_m - self.ego.y_m) for o in self.others]
        order = np.argsort(d, kind="stable")[:k]
        return tuple(self.others[i] for i in order)

    def to_dict(self) -> dict[str, Any]:
        def v(s: VehicleState) -> dict[str, Any]:
            d = {
                "x_m": s.x_m, "y_m": s.y_m, "heading_rad": s.heading_rad, "speed_mps": s.speed_mps,
                "length_m": s.length_m, "width_m": s.width_m, "lane": s.lane, "crashed": s.crashed,
            }
            if s.vehicle_id >= 0:
                d["vehicle_id"] = s.vehicle_id
            return d

        return {"time_s": self.time_s, "ego": v(self.ego), "others": [v(o) for o in self.others]}

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> WorldState:
        return cls(
            ego=VehicleState(**d["ego"]),
            others=tuple(VehicleState(**o) for o in d["others"]),
            time_s=float(d.get("time_s", 0.0)),
        )


@dataclass(frozen=True)
class WorldSet:
    """A set-valued world state: each vehicle's (x, y, heading, speed) lies in a box.

    Attributes:
        nominal: the measured world state.
        ego_set: box over the ego's 4-D state.
        other_sets: one box per other vehicle.
        prior: what an earlier certificate's prediction still bounds of the others
            (:class:`rta.spec.premises.Prior`, set by the runtime monitor), or ``None``.
    """

    nominal: WorldState
    ego_set: Interval
    other_sets: tuple[Interval, ...]
    prior: Any = field(default=None, compare=False, repr=False)

    @classmethod
    def around(
        cls,
        world: WorldState,
        *,
        position_m: float = 0.0,
        heading_rad: float = 0.0,
        speed_mps: float = 0.0,
    ) -> WorldSet:
        """Boxes of half-widths (position, position, heading, speed) around every vehicle."""
        _finite("WorldSet.around", position_m=position_m, heading_rad=heading_rad, speed_mps=speed_mps)
        if min(position_m, heading_rad, speed_mps) < 0:
            raise InvalidInputError(
                f"WorldSet.around: expected non-negative errors, got {position_m}, {heading_rad}, {speed_mps}"
            )
        r = np.array([position_m, position_m, heading_rad, speed_mps], dtype=np.float64)
        # the states are finite by VehicleState's validation: the boxes need no re-checking.
        # One array for every vehicle: the same elementwise bounds as each state -+ r, the
        # boxes rows of one block (Interval._from_rows)
        vs = (world.ego, *world.others)
        S = np.array([(v.x_m, v.y_m, v.heading_rad, v.speed_mps) for v in vs], dtype=np.float64)
        lo, hi = S - r, S + r
        boxes = Interval._from_rows(lo, hi)
        out = cls(nominal=world, ego_set=boxes[0], other_sets=boxes[1:])
        if len(vs) > 1:
            rad = 0.5 * (hi[1:] - lo[1:])  # every box's radius (Interval.radius), elementwise
            if np.isfinite(rad).all():
                # the cached errors as their properties compute them (a max of finite floats
                # does not depend on the order)
                out.__dict__["position_error_m"] = float(np.maximum(rad[:, 0], rad[:, 1]).max())
                out.__dict__["speed_error_mps"] = float(rad[:, 3].max())
        return out

    @functools.cached_property
    def position_error_m(self) -> float:
        """The largest position half-width over the other vehicles' boxes."""
        if not self.other_sets:
            return 0.0
        return float(max(max(b.radius[0], b.radius[1]) for b in self.other_sets))

    @functools.cached_property
    def speed_error_mps(self) -> float:
        if not self.other_sets:
            return 0.0
        return float(max(b.radius[3] for b in self.other_sets))

    def sample(self, rng: np.random.Generator) -> WorldState:
        """A world state drawn uniformly from the set (footprints and flags as the nominal)."""
        def draw(box: Interval, base: VehicleState) -> VehicleState:
            s = rng.uniform(box.lower, box.upper)
            return VehicleState(float(s[0]), float(s[1]), float(s[2]), float(s[3]), base.length_m,
                                base.width_m, base.lane, base.crashed)

        return WorldState(
            ego=draw(self.ego_set, self.nominal.ego),
            others=tuple(draw(b, o) for b, o in zip(self.other_sets, self.nominal.others, strict=True)),
            time_s=self.nominal.time_s,
        )
