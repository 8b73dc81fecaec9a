"""Regions of relative states partitioned into cells, and the simulations that falsify them.

A :class:`Region` is a grid over two relative coordinates of one other vehicle:

* ``kind="leader"``: the leader in the ego's lane — footprint gap ahead (m) × relative speed
  ``v_ego - v_leader`` (m/s);
* ``kind="follower"``: the follower in the adjacent (target) lane — footprint gap behind (m) ×
  relative speed ``v_ego - v_follower`` (m/s).

The ego stands at ``x = 200 m`` in ``lane`` with heading 0 and speed in
``ego_speed_mps ± ego_speed_width_mps``. A :class:`Cell`'s world set is a box over the ego's
and the other vehicle's states that contains every world state of the cell (sound for
proofs); falsification samples the cell itself (its corners, centre and random points).

A counterexample is an :class:`rta.trace.Trace` from a cell's world: the controller (a spec of
:func:`rta.registry.controller_from_spec`) guarded by the certified backup (``role="guarded"``,
the toolkit's BC: the monitor in BC mode) or alone, the disturbance of the other vehicles, the
number of policy steps; ``simplex-drive replay`` runs it in highway-env.
"""

from __future__ import annotations

import json
import math
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

from reach import Interval
from reach.errors import InvalidInputError, UnknownOptionError
from rta.constants import LANE_WIDTH_M
from rta.trace import NeverAC
from rta.world import VehicleState, WorldSet, WorldState

__all__ = ["Region", "Cell", "NeverAC"]

EGO_X_M = 200.0


@dataclass(frozen=True)
class Region:
    kind: str = "leader"
    gap_m: tuple[float, float, int] = (0.0, 60.0, 12)
    rel_speed_mps: tuple[float, float, int] = (-10.0, 15.0, 10)
    ego_speed_mps: float = 20.0
    ego_speed_width_mps: float = 0.25
    lane: int = 1
    other_lane: int | None = None  # follower kind: default lane + 1
    lane_width_m: float = LANE_WIDTH_M
    length_m: float = 5.0
    width_m: float = 2.0
    # the coordinates a cell does not grid, as ranges every cell's world set covers (a box
    # over all of them; sampled at their ends and uniformly): the ego's heading and lateral
    # offset from its lane centre, the other vehicle's lateral offset from its lane centre
    ego_heading_rad: tuple[float, float] = (0.0, 0.0)
    ego_offset_m: tuple[float, float] = (0.0, 0.0)
    other_offset_m: tuple[float, float] = (0.0, 0.0)

    def __post_init__(self) -> None:
        if self.kind not in ("leader", "follower"):
            raise InvalidInputError(f"Region: expected kind 'leader' or 'follower', got {self.kind!r}")
        for name in ("gap_m", "rel_speed_mps"):
            lo, hi, n = getattr(self, name)
            if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi) or int(n) < 1:
                raise InvalidInputError(f"Region: expected {name} (lo < hi, n >= 1), got {getattr(self, name)!r}")
        if self.gap_m[0] < 0 or self.ego_speed_mps < 0 or self.ego_speed_width_mps < 0:
            raise InvalidInputError("Region: expected gaps >= 0 and an ego speed >= 0")
        for name in ("ego_heading_rad", "ego_offset_m", "other_offset_m"):
            r = getattr(self, name)
            if len(r) != 2 or not all(math.isfinite(x) for x in r) or r[0] > r[1]:
                raise InvalidInputError(f"Region: expected {name} a range (lo <= hi), got {r!r}")

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> Region:
        from rta.schemas import validate

        if not isinstance(d, dict):
            raise InvalidInputError(f"Region: expected an object, got {type(d).__name__}")
        known = set(cls.__dataclass_fields__)
        if not set(d) - known:
            validate(d, "region", "Region")
        unknown = set(d) - known
        if unknown:
            raise UnknownOptionError(f"Region: unknown keys {sorted(unknown)}; expected some of {sorted(known)}")
        kw = dict(d)
        for name in ("gap_m", "rel_speed_mps"):
            if name in kw:
                try:
                    lo, hi, n = kw[name]
                    kw[name] = (float(lo), float(hi), int(n))
                except (TypeError, ValueError):
                    raise InvalidInputError(
                        f"Region: expected {name} as [lo, hi, number of cells], got {kw[name]!r}"
                    ) from None
        for name in ("ego_heading_rad", "ego_offset_m", "other_offset_m"):
            if name in kw:
                try:
                    lo, hi = kw[name]
                    kw[name] = (float(lo), float(hi))
                except (TypeError, ValueError):
                    raise InvalidInputError(f"Region: expected {name} as [lo, hi], got {kw[name]!r}") from None
        return cls(**kw)

    @classmethod
    def load(cls, path: str | Path) -> list[Region]:
        """One region or a list of them from a JSON file."""
        p = Path(path)
        if not p.exists():
            raise InvalidInputError(f"Region.load: expected a JSON file, got {str(p)!r} (missing)")
        try:
            d = json.loads(p.read_text())
        except (json.JSONDecodeError, UnicodeDecodeError) as exc:
            raise InvalidInputError(f"Region.load: {p} is not JSON: {exc}") from None
        return [cls.from_dict(x) for x in (d if isinstance(d, list) else [d])]

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)

    @property
    def other_lane_index(self) -> int:
        return (
            self.lane if self.kind == "leader" else (self.other_lane if self.other_lane is not None else self.lane + 1)
        )

    def cells(self) -> list[Cell]:
        g = np.linspace(self.gap_m[0], self.gap_m[1], int(self.gap_m[2]) + 1)
        r = np.linspace(self.rel_speed_mps[0], self.rel_speed_mps[1], int(self.rel_speed_mps[2]) + 1)
        return [Cell(i, j, (float(g[i]), float(g[i + 1])), (float(r[j]), float(r[j + 1])))
                for i in range(len(g) - 1) for j in range(len(r) - 1)]


@dataclass(frozen=True)
class Cell:
    i: int
    j: int
    gap_m: tuple[float, float]
    rel_speed_mps: tuple[float, float]

    def record(self, obligation: str, region: dict[str, Any], status: str, detail: str, **extra: Any) -> dict[str, Any]:
        """The report's entry for this cell (``region`` as ``Region.to_dict``)."""
        return {"obligation": obligation, "region": region, "i": self.i, "j": self.j, "gap_m": list(self.gap_m),
                "rel_speed_mps": list(self.rel_speed_mps), "status": status, "detail": detail, **extra}

    def _other_x(self, region: Region, gap: float) -> float:
        L = region.length_m
        return EGO_X_M + L + gap if region.kind == "leader" else EGO_X_M - L - gap

    def world(self, region: Region, gap: float, rel: float, ego_speed: float | None = None,
              fixed: tuple[float, float, float] = (0.0, 0.0, 0.0)) -> WorldState:
        """The concrete world of this cell at (gap, relative speed) and ``fixed`` = (ego
        heading, ego offset, other offset)."""
        ve = region.ego_speed_mps if ego_speed is None else ego_speed
        ye = region.lane * region.lane_width_m + fixed[1]
        yo = region.other_lane_index * region.lane_width_m + fixed[2]
        ego = VehicleState(EGO_X_M, ye, fixed[0], ve, region.length_m, region.width_m, region.lane)
        other = VehicleState(self._other_x(region, gap), yo, 0.0, max(ve - rel, 0.0), region.length_m, region.width_m,
                             region.other_lane_index)
        return WorldState(ego, (other,))

    def world_set(self, region: Region) -> WorldSet:
        """A box world set containing every world state of the cell."""
        ve, w = region.ego_speed_mps, region.ego_speed_width_mps
        mid = tuple(0.5 * sum(getattr(region, n)) for n in ("ego_heading_rad", "ego_offset_m", "other_offset_m"))
        nominal = self.world(region, 0.5 * sum(self.gap_m), 0.5 * sum(self.rel_speed_mps), fixed=mid)  # type: ignore[arg-type]
        e, o = nominal.ego, nominal.others[0]
        ye = region.lane * region.lane_width_m
        yo = region.other_lane_index * region.lane_width_m
        (h0, h1), (eo0, eo1), (oo0, oo1) = region.ego_heading_rad, region.ego_offset_m, region.other_offset_m
        ego_box = Interval([e.x_m, ye + eo0, h0, max(ve - w, 0.0)], [e.x_m, ye + eo1, h1, ve + w])
        xs = sorted(self._other_x(region, g) for g in self.gap_m)
        v_lo = max(ve - w - self.rel_speed_mps[1], 0.0)
        v_hi = max(ve + w - self.rel_speed_mps[0], 0.0)
        other_box = Interval([xs[0], yo + oo0, 0.0, v_lo], [xs[1], yo + oo1, 0.0, max(v_hi, v_lo)])
        # the nominal world is the boxes' centres: the spec and the monitor read a world set as
        # nominal +- its largest half-widths, which then covers each box even where a speed
        # bound was clipped at 0
        from dataclasses import replace

        nominal = WorldState(replace(e, speed_mps=float(ego_box.center[3])),
                             (replace(o, x_m=float(other_box.center[0]), speed_mps=float(other_box.center[3])),))
        return WorldSet(nominal, ego_box, (other_box,))

    def samples(self, region: Region, n_random: int, rng: np.random.Generator) -> list[WorldState]:
        """Corners, centre and ``n_random`` uniform points of the cell (ego speed nominal at the
        corners and centre, uniform in its band at the random points)."""
        ranges = (region.ego_heading_rad, region.ego_offset_m, region.other_offset_m)
        lo = tuple(r[0] for r in ranges)
        hi = tuple(r[1] for r in ranges)
        mid = tuple(0.5 * (r[0] + r[1]) for r in ranges)
        pts: list[tuple[float, float, float | None, tuple[float, ...]]] = [
            (g, r, None, f) for g in self.gap_m for r in self.rel_speed_mps for f in ({lo, hi} if lo != hi else {mid})]
        pts.append((0.5 * sum(self.gap_m), 0.5 * sum(self.rel_speed_mps), None, mid))
        w = region.ego_speed_width_mps
        for _ in range(n_random):
            pts.append((float(rng.uniform(*self.gap_m)), float(rng.uniform(*self.rel_speed_mps)),
                        float(rng.uniform(region.ego_speed_mps - w, region.ego_speed_mps + w)),
                        tuple(float(rng.uniform(*r)) if r[0] < r[1] else r[0] for r in ranges)))
        return [self.world(region, g, r, None if v is None else max(v, 0.0), fixed=f) for g, r, v, f in pts]  # type: ignore[arg-type]


