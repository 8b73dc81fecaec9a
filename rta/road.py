"""The road as a value: its lanes, their centres, widths and order — the one place where "which
lane is y in" is computed.

Table II's road is straight: ``lanes`` lanes of ``lane_width_m``, centres at
``y = i * lane_width_m`` (highway-env's ``StraightLane`` network of ``highway-v0``), lane 0 the
leftmost. The spec (:class:`rta.spec.SafetySpec`), the prediction of the others
(:mod:`rta.spec.prediction`), the premise check (:mod:`rta.spec.premises`), the monitor's
progress rule and the responsibility rule read lanes from here. ``rta.highway.adapter.road_from_env``
builds one from an environment's road network (and refuses a network this road cannot
represent).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from reach.errors import InvalidInputError
from rta.constants import LANE_WIDTH_M, LANES

__all__ = ["Road"]


@dataclass(frozen=True)
class Road:
    """A straight road of ``lanes`` parallel lanes of ``lane_width_m``, lane ``i``'s centre at
    ``y = i * lane_width_m``; the road's edges half a lane beyond the outer centres."""

    lanes: int = LANES
    lane_width_m: float = LANE_WIDTH_M

    def __post_init__(self) -> None:
        if isinstance(self.lanes, bool) or not isinstance(self.lanes, int) or self.lanes < 1:
            raise InvalidInputError(f"Road: expected lanes an int >= 1, got {self.lanes!r}")
        w = self.lane_width_m
        if isinstance(w, bool) or not isinstance(w, (int, float)) or not 0.0 < w < math.inf:
            raise InvalidInputError(f"Road: expected lane_width_m a finite number > 0, got {w!r}")

    @property
    def y_min_m(self) -> float:
        """The road's left edge (lane 0's outer boundary)."""
        return -self.lane_width_m / 2

    @property
    def y_max_m(self) -> float:
        """The road's right edge."""
        return (self.lanes - 0.5) * self.lane_width_m

    def lane_center(self, lane: int) -> float:
        return lane * self.lane_width_m

    def lane_of(self, y_m: float) -> int:
        """The lane whose band holds ``y_m`` (the nearest centre), clamped to the road's lanes."""
        return int(min(max(round(y_m / self.lane_width_m), 0), self.lanes - 1))

    def in_lane(self, y_m: float, lane: int) -> bool:
        """Whether ``y_m`` lies strictly inside ``lane``'s band (within half a width of its centre)."""
        return abs(y_m - self.lane_center(lane)) < self.lane_width_m / 2

    def lanes_covered(self, y_lo: float, y_hi: float) -> set[int]:
        """The lanes that the band ``[y_lo, y_hi]`` overlaps, clamped to the road before counting:
        a diverged set (metres to kilometres wide) must not make this a loop over millions of
        lane indices."""
        w = self.lane_width_m
        a = (y_lo + w / 2) / w
        b = (y_hi + w / 2) / w - 1e-12
        lo = 0 if not math.isfinite(a) or a < 0 else min(math.floor(a), self.lanes)
        hi = self.lanes - 1 if not math.isfinite(b) or b > self.lanes else max(math.floor(b), -1)
        return set(range(max(lo, 0), min(hi, self.lanes - 1) + 1))

    def lanes_covered_ranges(self, y_lo: np.ndarray, y_hi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`lanes_covered` of many bands at once, as index ranges: arrays ``(first, last)``
        with ``lanes_covered(y_lo[j], y_hi[j]) == set(range(first[j], last[j] + 1))`` (empty
        where ``first > last``); the same arithmetic, elementwise."""
        w = self.lane_width_m
        a = (np.asarray(y_lo, dtype=float) + w / 2) / w
        b = (np.asarray(y_hi, dtype=float) + w / 2) / w - 1e-12
        with np.errstate(invalid="ignore"):
            fa = np.where(np.isfinite(a), np.floor(np.where(np.isfinite(a), a, 0.0)), 0.0)
            fb = np.where(np.isfinite(b), np.floor(np.where(np.isfinite(b), b, 0.0)), 0.0)
            lo = np.where(~np.isfinite(a) | (a < 0), 0, np.minimum(fa, self.lanes))
            hi = np.where(~np.isfinite(b) | (b > self.lanes), self.lanes - 1, np.maximum(fb, -1))
        first = np.maximum(lo, 0).astype(np.int64)
        last = np.minimum(hi, self.lanes - 1).astype(np.int64)
        return first, last

