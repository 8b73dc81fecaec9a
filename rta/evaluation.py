"""The evaluation's old home, kept so existing imports work: the code is in :mod:`rta.eval`
(episodes, responsibility, metrics, campaigns), :mod:`rta.simplex` (the monitor as a
controller) and :mod:`rta.registry` (names). Nothing in the package imports this module."""

from __future__ import annotations

from typing import Any

from rta.eval.campaign import _run_one, evaluate
from rta.eval.episode import EpisodeRecord, _nearest, record_from_dict, run_episode
from rta.eval.metrics import aggregate, reason_class, speed_accounting
from rta.eval.responsibility import (
    REVERSING_MPS,
    _ahead_or_beside_caused,
    _counterpart,
    _ego_caused,
    _follower_caused,
    _lanes,
    _vehicle_hit,
    _x_extent,
    _y_extent,
)
from rta.registry import ADVANCED
from rta.registry import BUILTINS as CONTROLLERS
from rta.simplex import SimplexController

__all__ = ["EpisodeRecord", "run_episode", "aggregate", "CONTROLLERS", "ADVANCED", "make_controller",
           "SimplexController", "record_from_dict", "evaluate", "reason_class", "speed_accounting", "REVERSING_MPS"]
_COMPAT = (_run_one, _nearest, _ahead_or_beside_caused, _counterpart, _ego_caused, _follower_caused, _lanes,
           _vehicle_hit, _x_extent, _y_extent)


def make_controller(name: str, horizon_periods: int | None = None, intervention: str | None = None) -> Any:
    """A controller by name (:func:`rta.registry.make`)."""
    from rta.registry import make

    return make(name, horizon_periods, intervention)
