"""One episode's record (:class:`EpisodeRecord`, its fields defined in
:mod:`rta.eval.episode`) and its JSON form (:meth:`EpisodeRecord.to_dict`,
:func:`record_from_dict`)."""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field
from typing import Any

__all__ = ["EpisodeRecord", "record_from_dict"]


@dataclass
class EpisodeRecord:
    controller: str
    density: float
    seed: int
    steps: int = 0
    collided: bool = False
    ego_caused: bool = False
    collision_step: int | None = None
    reached_target_lane: bool = False
    target_lane_step: int | None = None
    avg_speed_mps: float = float("nan")
    traffic_speed_mps: float = float("nan")
    min_distance_m: float = float("nan")
    avg_min_distance_m: float = float("nan")
    min_gap_m: float = float("nan")
    avg_min_gap_m: float = float("nan")
    decision_ms_median: float = float("nan")
    decision_ms_p99: float = float("nan")
    env_step_ms_median: float = float("nan")
    fallback_steps: int = 0
    speed_first20_mps: float = float("nan")
    assumption_violations: int | None = None  # None: run before the runtime premise check existed
    outside_guarantee: bool | None = None
    initial_state_ok: bool = True
    bc_active_ratio: float | None = None
    switches: int | None = None
    error: str | None = None
    extra: dict[str, Any] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        d = asdict(self)
        for k, v in list(d.items()):
            if isinstance(v, float) and not math.isfinite(v):
                d[k] = None
        return d


_OPTIONAL = ("collision_step", "target_lane_step", "bc_active_ratio", "switches", "error")


def record_from_dict(d: dict[str, Any]) -> EpisodeRecord:
    """Inverse of :meth:`EpisodeRecord.to_dict` (``None`` figures back to NaN)."""
    kw: dict[str, Any] = {k: (v if v is not None or k in _OPTIONAL else float("nan")) for k, v in d.items()}
    return EpisodeRecord(**kw)
