"""The premise check's records: a reported :class:`PremiseViolation` and the
:class:`Expectation` a decision leaves for the check at the next one, and the tolerance the
check compares with (:mod:`rta.spec.premises`)."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any

import numpy as np

from rta.spec.prediction import OthersPrediction

__all__ = ["PremiseViolation", "Expectation"]

_TOL = 1e-6


@dataclass(frozen=True)
class PremiseViolation:
    """One observed violation of a premise.

    Attributes:
        vehicle: index into ``world.others``.
        premise: ``"longitudinal"``, ``"speed"``, ``"footprint"``, ``"band"``, ``"cut-in"``, ``"reversing"`` or
            ``"crashed-inside"``.
        amount: by how much (m, m/s or m/s², see ``detail``).
        detail: what was predicted and what came.
    """

    vehicle: int
    premise: str
    amount: float
    detail: str

    def to_dict(self) -> dict[str, Any]:
        return {"vehicle": self.vehicle, "premise": self.premise, "amount": round(float(self.amount), 4),
                "detail": self.detail}


@dataclass(frozen=True)
class Expectation:
    """What the model predicts for every other vehicle after a decision, at the times of
    ``prediction.times_s`` (relative to the decision, made at world time ``time_s``).

    ``ids``: each vehicle's identity (:attr:`~rta.world.VehicleState.vehicle_id`, ``-1`` when
    the world carries none); the check matches vehicles by it.
    """

    prediction: OthersPrediction
    y_allowed: tuple[tuple[tuple[float, float], ...], ...]
    ego_lanes: frozenset[int]
    n_others: int
    seen_m: float = 3.0  # a deciding vehicle sees the ego in a lane within this of its centre
    ids: tuple[int, ...] = ()
    time_s: float = 0.0
    period_s: float = 0.5
    tail_lo: np.ndarray | None = dataclasses.field(default=None, repr=False, compare=False)
    tail_hi: np.ndarray | None = dataclasses.field(default=None, repr=False, compare=False)

    # what the check reads of the expectation at every observation, made once
    # (rta.spec.premise_scene._expected_arrays)
    _memo: dict = dataclasses.field(default_factory=dict, init=False, repr=False, compare=False)



def _memo(expected: Expectation) -> dict:
    """``expected._memo`` (made where an expectation came without one: unpickled from before it)."""
    memo = expected.__dict__.get("_memo")
    if memo is None:
        memo = {}
        object.__setattr__(expected, "_memo", memo)
    return memo
