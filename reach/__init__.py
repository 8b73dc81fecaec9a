"""reach: sound set-based reachability for highway-env's kinematic bicycle.

The package sees numbers and sets, never an environment. Public API:

* sets: :class:`Zonotope`, :class:`Interval` (a box is a zonotope);
* the plant: :class:`BicycleParams`, :func:`simulate_bicycle` (highway-env's ``Vehicle.step``
  to the letter);
* reachability: :class:`ReachProblem` solved by ``reach.solve.solve`` with :class:`ZonotopeMethod` or
  :class:`TaylorMethod`; behind them :func:`reach_bicycle` -> :class:`Flowpipe` (zonotopes) and
  :func:`reach_bicycle_taylor` -> :class:`TaylorFlowpipe` (Taylor models: tighter where the
  heading spreads), one protocol (:class:`FlowpipeLike`);
* occupancy: :func:`ego_occupancy` (and its boxes, :func:`ego_occupancy_hulls`), :func:`other_vehicle_occupancy`,
  :func:`clearance`.
"""

from reach.bicycle import BicycleParams, bicycle_euler_step, bicycle_ode_rhs, simulate_bicycle
from reach.errors import (
    InvalidInputError,
    NonFiniteError,
    SetTooLargeError,
    ShapeError,
    SimplexDriveError,
    SolverError,
    UnknownOptionError,
)
from reach.occupancy import (
    Clearance,
    OtherVehicleBounds,
    clearance,
    ego_occupancy,
    ego_occupancy_hulls,
    footprint_offsets,
    other_vehicle_occupancy,
    other_vehicle_reach,
)
from reach.sets import Interval, SupportBound, TaylorModel, TaylorModelSet, Zonotope
from reach.solve import (
    INTEGRATIONS,
    CorrelatedInputSet,
    Flowpipe,
    FlowpipeLike,
    ReachProblem,
    TaylorFlowpipe,
    TaylorMethod,
    ZonotopeMethod,
    reach_bicycle,
    reach_bicycle_taylor,
)

__version__ = "0.1.0"

__all__ = [
    "ReachProblem",
    "ZonotopeMethod",
    "TaylorMethod",
    "FlowpipeLike",
    "Zonotope",
    "Interval",
    "BicycleParams",
    "simulate_bicycle",
    "bicycle_euler_step",
    "bicycle_ode_rhs",
    "reach_bicycle",
    "Flowpipe",
    "CorrelatedInputSet",
    "reach_bicycle_taylor",
    "TaylorFlowpipe",
    "TaylorModel",
    "TaylorModelSet",
    "SupportBound",
    "INTEGRATIONS",
    "ego_occupancy",
    "ego_occupancy_hulls",
    "other_vehicle_occupancy",
    "other_vehicle_reach",
    "OtherVehicleBounds",
    "footprint_offsets",
    "clearance",
    "Clearance",
    "SimplexDriveError",
    "InvalidInputError",
    "ShapeError",
    "NonFiniteError",
    "UnknownOptionError",
    "SolverError",
    "SetTooLargeError",
]
