"""Hypothesis strategies for safety tests of Simplex-Drive (importable in users' test suites).

* :func:`world_states` — a lane layout, then vehicles consistent with it (no overlap at
  ``t = 0``), shrinking toward fewer vehicles and lower speeds;
* :func:`scenario_seeds` — (density, seed) of the Table II scenario;
* :func:`traffic_scenarios` — a lane layout, then traffic consistent with it (a
  :class:`TrafficScenario`, ``make_env()`` builds it in highway-env);
* :func:`advanced_controllers` — ACs to put behind the monitor: constant, random constant,
  bang-bang, adversarial toward the nearest vehicle, the shipped PPO, the PPO with bounded
  noise (:class:`NoisyController`);
* :func:`disturbances` — measurement errors and other-vehicle behaviours (hard braking,
  acceleration jitter) inside a declared :class:`~rta.spec.Assumptions` model;
* :func:`monitor_configs` — the monitor's configuration: the intervention (``switch`` or
  ``filter``), ``bc_filter``, the horizon k, the progress rule's settings, the filter's
  bisection steps, the plant's period and sub-steps; a dict of :class:`Trace` fields
  (``Trace(ac, ..., **config)``) that the plugin's ``simplex_shield`` factory takes too.

Traces are data: :class:`rta.trace.Trace` (the scenario or a world, the controller as a spec dict
and its role, the disturbance, the monitor's configuration, the steps; re-exported here) runs
with :func:`run_trace` — which checks, at every decision, what the decision's source relies on
(:func:`rta.trace.check_decision`: every applied command but the backup's recoverable, the AC's
own with ``R(s, AC, kΔt) ⊆ phi_safe``) — and replays from the command line with
``simplex-drive replay TRACE`` (a JSON file or the JSON text itself). A failing property prints
that command for its shrunk example.

Every strategy validates its arguments up front.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from hypothesis import strategies as st

from reach.errors import InvalidInputError
from rta.constants import LANE_WIDTH_M, POLICY_PERIOD_S, SUBSTEPS_PER_PERIOD
from rta.controllers.base import ActuatorLimits
from rta.highway.disturbance import Disturbance
from rta.registry import NAMES, BangBang, NoisyController, TowardNearest, controller_from_spec, controller_spec
from rta.trace import MONITOR_DEFAULTS, MONITOR_FIELDS, Trace, TraceResult, check_decision, run_trace
from rta.world import VehicleState, WorldState

__all__ = [
    "world_states",
    "scenario_seeds",
    "traffic_scenarios",
    "TrafficScenario",
    "advanced_controllers",
    "advanced_controller_specs",
    "disturbances",
    "monitor_configs",
    "MONITOR_FIELDS",
    "MONITOR_DEFAULTS",
    "BangBang",
    "TowardNearest",
    "NoisyController",
    "Disturbance",
    "controller_from_spec",
    "controller_spec",
    "Trace",
    "TraceResult",
    "run_trace",
    "check_decision",
]


@st.composite
def world_states(draw: st.DrawFn, lanes: int = 3, max_others: int = 6, lane_width_m: float = LANE_WIDTH_M,
                 max_speed_mps: float = 25.0) -> WorldState:
    """A world: the ego centred in some lane, then up to ``max_others`` vehicles in lanes of
    the layout, none overlapping the ego or each other (centres at least 7 m apart in a
    lane). Shrinks toward fewer vehicles, lane 0, lower speeds."""
    if lanes < 1 or max_others < 0 or max_speed_mps <= 0:
        raise InvalidInputError(
            f"world_states: expected lanes >= 1, max_others >= 0, max_speed > 0, got {lanes}, {max_others}, "
            f"{max_speed_mps}"
        )
    ego_lane = draw(st.integers(0, lanes - 1))
    ego = VehicleState(0.0, ego_lane * lane_width_m, 0.0, draw(st.floats(0.0, min(20.0, max_speed_mps))))
    n = draw(st.integers(0, max_others))
    taken: dict[int, list[float]] = {ln: [0.0] if ln == ego_lane else [] for ln in range(lanes)}
    others = []
    for _ in range(n):
        lane = draw(st.integers(0, lanes - 1))
        x = draw(st.floats(-60.0, 80.0))
        if any(abs(x - t) < 7.0 for t in taken[lane]):
            continue
        taken[lane].append(x)
        others.append(VehicleState(x, lane * lane_width_m, 0.0, draw(st.floats(0.0, max_speed_mps))))
    return WorldState(ego, tuple(others))


@dataclass(frozen=True)
class TrafficScenario:
    """A drawn road: ``lanes`` lanes, the density it was drawn at, and the world on it."""

    lanes: int
    density: float
    world: WorldState

    def make_env(self) -> Any:
        from rta.highway import env_from_world

        return env_from_world(self.world, lanes_count=self.lanes)


@st.composite
def traffic_scenarios(draw: st.DrawFn, density: tuple[float, float] = (0.5, 2.0), lanes: tuple[int, int] = (2, 4),
                      max_vehicles: int = 12, lane_width_m: float = LANE_WIDTH_M) -> TrafficScenario:
    """A lane layout, then traffic consistent with it: the lane count, the density (the
    scenario's label and highway-env's setting), the ego at x = 200 m in some lane at 10-20
    m/s, then up to ``max_vehicles`` vehicles, each its own draw — a lane, a position 60 m
    behind to 120 m ahead of the ego, a speed of 10-20 m/s, heading along the road — dropped
    when it would come within 8 m of the ego or of a vehicle already placed in its lane.
    Each vehicle being one element of a list, shrinking removes any vehicle that is irrelevant
    to a failure (not only the last drawn), and moves the rest toward the ego, lane 0, lower
    speeds."""
    if not (0 < density[0] <= density[1]) or not (1 <= lanes[0] <= lanes[1]) or max_vehicles < 0:
        raise InvalidInputError(
            f"traffic_scenarios: expected 0 < density lo <= hi, 1 <= lanes lo <= hi, max_vehicles >= 0, "
            f"got {density}, {lanes}, {max_vehicles}"
        )
    n_lanes = draw(st.integers(*lanes))
    d = draw(st.floats(*density))
    ego_lane = draw(st.integers(0, n_lanes - 1))
    ego = VehicleState(200.0, ego_lane * lane_width_m, 0.0, draw(st.floats(10.0, 20.0)), lane=ego_lane)
    drawn = draw(st.lists(st.tuples(st.integers(0, n_lanes - 1), st.floats(-60.0, 120.0), st.floats(10.0, 20.0)),
                          max_size=max_vehicles))
    others: list[VehicleState] = []
    taken: dict[int, list[float]] = {ln: ([200.0] if ln == ego_lane else []) for ln in range(n_lanes)}
    for lane, dx, v in drawn:
        x = 200.0 + dx
        if any(abs(x - t) < 8.0 for t in taken[lane]):
            continue
        taken[lane].append(x)
        others.append(VehicleState(x, lane * lane_width_m, 0.0, v, lane=lane))
    return TrafficScenario(n_lanes, d, WorldState(ego, tuple(others)))


def scenario_seeds(
    densities: tuple[float, ...] = (1.0, 1.5, 2.0), max_seed: int = 10_000
) -> st.SearchStrategy[tuple[float, int]]:
    """(density, seed) pairs of the Table II scenario; shrinks toward the first density, seed 0."""
    if not densities or any(d <= 0 for d in densities) or max_seed < 0:
        raise InvalidInputError(
            f"scenario_seeds: expected positive densities and max_seed >= 0, got {densities}, {max_seed}"
        )
    return st.tuples(st.sampled_from(list(densities)), st.integers(0, max_seed))


_AC_KINDS = ("constant", "random", "bang-bang", "adversarial", "ppo", "ppo-noise", "orca-drive")


@st.composite
def advanced_controller_specs(
    draw: st.DrawFn,
    include: tuple[str, ...] = ("constant", "random", "bang-bang", "adversarial"),
    ppo_weights: str | None = None,
) -> dict[str, Any]:
    """The spec dict of an AC (see :func:`advanced_controllers`)."""
    if not include or set(include) - set(_AC_KINDS):
        raise InvalidInputError(f"advanced_controllers: expected kinds among {list(_AC_KINDS)}, got {include!r}")
    kind = draw(st.sampled_from(list(include)))
    lim = ActuatorLimits()
    if kind == "constant":
        return {
            "kind": "constant",
            "name": "constant",
            "accel": draw(st.sampled_from([0.5, 5.0, -1.0])),
            "steering": 0.0,
        }
    if kind == "random":
        return {
            "kind": "constant",
            "name": "random-constant",
            "accel": draw(st.floats(lim.accel_min_mps2, lim.accel_max_mps2)),
            "steering": draw(st.floats(-lim.steering_max_rad, lim.steering_max_rad)),
        }
    if kind == "bang-bang":
        return {
            "kind": "bang-bang",
            "first": [5.0, draw(st.floats(-0.2, 0.2))],
            "second": [-5.0, draw(st.floats(-0.2, 0.2))],
            "every": draw(st.integers(1, 4)),
        }
    if kind == "adversarial":
        return {"kind": "toward-nearest"}
    if kind == "orca-drive":
        return {"kind": "orca-drive"}
    ppo: dict[str, Any] = {"kind": "ppo"}
    if ppo_weights is not None:  # a registry name of a shipped policy (ppo-shield, ...) or a weights file
        named = NAMES.get(str(ppo_weights))
        ppo = (named.to_dict() if named is not None and named.kind == "ppo"
               else {"kind": "ppo", "weights": str(ppo_weights)})
    if kind == "ppo":
        return ppo
    return {"kind": "noisy", "base": ppo, "width": [draw(st.floats(0.0, 3.0)), draw(st.floats(0.0, 0.2))],
            "seed": draw(st.integers(0, 2**16))}


@st.composite
def advanced_controllers(draw: st.DrawFn, include: tuple[str, ...] = ("constant", "random", "bang-bang", "adversarial"),
                         ppo_weights: str | None = None) -> Any:
    """An AC for the monitor. ``include`` names the kinds among ``constant``, ``random``,
    ``bang-bang``, ``adversarial`` (toward the nearest vehicle), ``ppo`` (the shipped weights,
    or ``ppo_weights``: a weights file, or a registry name such as ``ppo-shield``), ``ppo-noise``
    (the PPO with bounded noise) and ``orca-drive`` (ORCA-Drive as the AC too)."""
    return controller_from_spec(draw(advanced_controller_specs(include, ppo_weights)))


@st.composite
def disturbances(draw: st.DrawFn, assumptions: Any = None, max_position_error_m: float = 0.2,
                 max_speed_error_mps: float = 0.2, max_heading_error_rad: float = 0.01) -> Disturbance:
    """A :class:`Disturbance` inside ``assumptions`` (default: highway-env's IDM model with no
    measurement error allowed beyond the given maxima). Shrinks toward no disturbance."""
    from rta.spec import Assumptions

    A = assumptions if assumptions is not None else Assumptions()
    if not isinstance(A, Assumptions):
        raise InvalidInputError(f"disturbances: expected an rta.Assumptions, got {type(A).__name__}")
    if min(max_position_error_m, max_speed_error_mps, max_heading_error_rad) < 0:
        raise InvalidInputError("disturbances: expected non-negative maxima")
    measured = draw(st.booleans())
    pe = draw(st.floats(0.0, max_position_error_m)) if measured else 0.0
    se = draw(st.floats(0.0, max_speed_error_mps)) if measured else 0.0
    he = draw(st.floats(0.0, max_heading_error_rad)) if measured else 0.0
    brake = draw(st.booleans())
    return Disturbance(
        position_error_m=pe,
        heading_error_rad=he,
        speed_error_mps=se,
        brake_rank=draw(st.integers(0, 3)) if brake else None,
        brake_start_step=draw(st.integers(0, 8)) if brake else 0,
        brake_steps=draw(st.integers(1, 8)) if brake else 0,
        brake_accel_mps2=draw(st.floats(A.accel_min_mps2, 0.0)) if brake else A.accel_min_mps2,
        jitter_mps2=draw(st.sampled_from([0.0, 0.5, 2.0])),
        seed=draw(st.integers(0, 2**16)),
    )


def _choices(name: str, values: Any) -> list[Any]:
    """``values`` as a non-empty list of choices, each valid for the :class:`Trace` field ``name``."""
    if isinstance(values, (str, bytes)) or not hasattr(values, "__iter__"):
        raise InvalidInputError(f"monitor_configs: expected {name} a tuple of choices, got {values!r}")
    out = list(values)
    if not out:
        raise InvalidInputError(f"monitor_configs: expected at least one choice of {name}, got none")
    return out


@st.composite
def monitor_configs(
    draw: st.DrawFn,
    interventions: tuple[str, ...] = ("switch", "filter"),
    bc_filter: tuple[bool, ...] = (False, True),
    horizons: tuple[int, ...] = (1, 2, 4),
    progress_periods: tuple[int | None, ...] = (2, None),
    creep_accel_mps2: tuple[float, ...] = (1.0,),
    block_lookahead_m: tuple[float, ...] = (60.0,),
    stall_resume_mps: tuple[tuple[float, float], ...] = ((10.0, 12.0),),
    filter_iterations: tuple[int, ...] = (4,),
    plants: tuple[tuple[float, int], ...] = ((POLICY_PERIOD_S, SUBSTEPS_PER_PERIOD),),
) -> dict[str, Any]:
    """The monitor's configuration, as a dict of :class:`Trace` fields (:data:`MONITOR_FIELDS`,
    the keywords of :class:`rta.monitor.RuntimeMonitor`): ``Trace(ac, ..., **config)``, or
    ``simplex_shield(..., **config)`` with the plugin's fixture.

    Each argument is the tuple of choices for one setting — a one-element tuple fixes it (e.g.
    ``interventions=("filter",)`` for a filter-mode shield); shrinking moves each toward its
    first choice:

    * ``interventions``: ``"switch"`` (the paper's Simplex) and/or ``"filter"`` (the recoverable
      command closest to the AC's proposal);
    * ``bc_filter``: whether the composite BC filters ORCA-Drive's command too;
    * ``horizons``: k, the AC check's periods (``horizon_periods``);
    * ``progress_periods``: the progress rule's stalled periods (``None``: the rule off);
    * ``creep_accel_mps2``, ``block_lookahead_m``: the creep's largest acceleration (0: no
      creep) and the blocked-lane trigger's distance (0: off);
    * ``stall_resume_mps``: ``(stall_speed_mps, resume_speed_mps)`` pairs;
    * ``filter_iterations``: the bisection's steps;
    * ``plants``: ``(period_s, substeps)`` pairs (Table II: ``(0.5, 5)``; highway-v0's own
      1 Hz / 15 Hz is ``(1.0, 15)``).

    Every choice is validated up front (as a :class:`Trace` field)."""
    choices = {
        "intervention": _choices("interventions", interventions),
        "bc_filter": _choices("bc_filter", bc_filter),
        "horizon_periods": _choices("horizons", horizons),
        "progress_periods": _choices("progress_periods", progress_periods),
        "creep_accel_mps2": _choices("creep_accel_mps2", creep_accel_mps2),
        "block_lookahead_m": _choices("block_lookahead_m", block_lookahead_m),
        "stall_resume": _choices("stall_resume_mps", stall_resume_mps),
        "filter_iterations": _choices("filter_iterations", filter_iterations),
        "plant": _choices("plants", plants),
    }
    probe = {"kind": "constant", "accel": 0.0, "steering": 0.0}
    for name, values in choices.items():
        for v in values:
            try:
                if name in ("stall_resume", "plant"):
                    a, b = v
                    keys = ("stall_speed_mps", "resume_speed_mps") if name == "stall_resume" \
                        else ("period_s", "substeps")
                    Trace(probe, **dict(zip(keys, (a, b), strict=True)))
                else:
                    Trace(probe, **{name: v})
            except InvalidInputError as exc:
                raise InvalidInputError(f"monitor_configs: {exc}") from None
            except (TypeError, ValueError) as exc:
                raise InvalidInputError(f"monitor_configs: expected {name} pairs, got {v!r}: {exc}") from None
    cfg = {k: draw(st.sampled_from(v)) for k, v in choices.items()}
    stall, resume = cfg.pop("stall_resume")
    period, substeps = cfg.pop("plant")
    cfg.update(stall_speed_mps=float(stall), resume_speed_mps=float(resume), period_s=float(period),
               substeps=int(substeps))
    return {k: cfg[k] for k in MONITOR_FIELDS}
