"""Reachability as problem / algorithm / solution.

* :class:`ReachProblem`: what is asked — the initial set over (x_m, y_m, heading_rad,
  speed_mps), the inputs (a set, one set per period, or a closed-loop callable), the number of
  policy periods, the period, the sub-steps and the vehicle; validated once, when it is made.
* the algorithms, small immutable structs with their options: :class:`ZonotopeMethod` (the
  conservative linearisation of :func:`reach.reach_bicycle`: Euler or continuous, order, input
  splits) and :class:`TaylorMethod` (the Taylor models of :func:`reach.reach_bicycle_taylor`:
  degree);
* :func:`solve`: the problem by the algorithm, returning a flowpipe of the one protocol
  :class:`FlowpipeLike` (step sets, times, the final set, the support and the outer polygon of
  the motion between sub-steps).

``reach_bicycle`` and ``reach_bicycle_taylor`` remain the functions that compute; ``solve`` is
the entry point that separates what is asked from how.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Protocol, runtime_checkable

from reach._validate import check_option, check_positive_float, check_positive_int
from reach.bicycle.params import BicycleParams
from reach.errors import InvalidInputError, ShapeError
from reach.sets.zonotope import Zonotope
from reach.solve.bicycle_reach import INTEGRATIONS, reach_bicycle
from reach.solve.taylor_reach import reach_bicycle_taylor

__all__ = ["ReachProblem", "ZonotopeMethod", "TaylorMethod", "solve", "FlowpipeLike"]


@runtime_checkable
class FlowpipeLike(Protocol):
    """What every flowpipe offers (:class:`reach.Flowpipe`, :class:`reach.TaylorFlowpipe`)."""

    step_sets: Any
    times_s: Any
    policy_period_s: float
    substeps: int
    params: BicycleParams

    @property
    def final_set(self) -> Any: ...

    @property
    def dt_s(self) -> float: ...

    def interval_support_upper(self, j: int, direction: Any) -> float: ...

    def interval_outer_polygon(self, j: int, dims: tuple[int, int] = (0, 1)) -> Any: ...


@dataclass(frozen=True)
class ReachProblem:
    """The question (see the module docstring); ``params`` defaults to highway-env's vehicle."""

    initial: Zonotope
    inputs: Any
    periods: int
    policy_period_s: float = 0.5
    substeps: int = 5
    params: BicycleParams | None = None

    def __post_init__(self) -> None:
        where = "ReachProblem"
        if not isinstance(self.initial, Zonotope):
            raise InvalidInputError(
                f"{where}: expected initial a reach.Zonotope or Interval over (x_m, y_m, heading_rad, "
                f"speed_mps), got {type(self.initial).__name__}"
            )
        if self.initial.dim != 4:
            raise ShapeError(f"{where}: expected a 4-D initial set, got dimension {self.initial.dim}")
        check_positive_int(self.periods, where=where, name="periods")
        check_positive_float(self.policy_period_s, where=where, name="policy_period_s")
        check_positive_int(self.substeps, where=where, name="substeps")
        if self.params is None:
            object.__setattr__(self, "params", BicycleParams.highway_env())
        elif not isinstance(self.params, BicycleParams):
            raise InvalidInputError(f"{where}: expected params a BicycleParams, got {type(self.params).__name__}")


@dataclass(frozen=True)
class ZonotopeMethod:
    """Conservative linearisation on zonotopes (:func:`reach.reach_bicycle`)."""

    integration: str = "euler"
    order: float = 8.0
    input_splits: int | tuple[int, int] = 1
    max_pieces: int = 4096

    def __post_init__(self) -> None:
        check_option(self.integration, INTEGRATIONS, where="ZonotopeMethod", name="integration")
        if not self.order >= 2:
            raise InvalidInputError(f"ZonotopeMethod: expected order >= 2, got {self.order!r}")


@dataclass(frozen=True)
class TaylorMethod:
    """Taylor models (:func:`reach.reach_bicycle_taylor`; Euler semantics, box inputs)."""

    degree: int = 3

    def __post_init__(self) -> None:
        if not (isinstance(self.degree, int) and 1 <= self.degree <= 6):
            raise InvalidInputError(f"TaylorMethod: expected degree an int in [1, 6], got {self.degree!r}")


def solve(problem: ReachProblem, method: ZonotopeMethod | TaylorMethod | None = None) -> FlowpipeLike:
    """The flowpipe of ``problem`` by ``method`` (default: :class:`ZonotopeMethod`)."""
    if not isinstance(problem, ReachProblem):
        raise InvalidInputError(f"solve: expected a ReachProblem, got {type(problem).__name__}")
    m = method if method is not None else ZonotopeMethod()
    common = {"policy_period_s": problem.policy_period_s, "substeps": problem.substeps, "params": problem.params}
    if isinstance(m, ZonotopeMethod):
        return reach_bicycle(problem.initial, problem.inputs, problem.periods, integration=m.integration, order=m.order,
                             input_splits=m.input_splits, max_pieces=m.max_pieces, **common)
    if isinstance(m, TaylorMethod):
        return reach_bicycle_taylor(problem.initial, problem.inputs, problem.periods, degree=m.degree, **common)
    raise InvalidInputError(f"solve: expected a ZonotopeMethod or TaylorMethod, got {type(m).__name__}")
