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
  acceleration jitter) inside a declared :class:`~rta.spec.Assumptions` model.

Traces are data: :class:`TraceSpec` (scenario, AC as a spec dict, disturbance, horizon,
decisions) runs with :func:`run_trace` and replays from the command line with
``simplex-drive replay TRACE`` (a JSON file or the JSON text itself). A failing property prints
that command for its shrunk example.

Every strategy validates its arguments up front.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from hypothesis import strategies as st

from reach import Interval
from reach.errors import InvalidInputError
from rta.constants import LANE_WIDTH_M
from rta.controllers.base import ActuatorLimits
from rta.highway.adapter import world_from_env
from rta.highway.disturbance import Disturbance
from rta.registry import BangBang, NoisyController, TowardNearest, controller_from_spec, controller_spec
from rta.world import VehicleState, WorldSet, WorldState

__all__ = [
    "world_states",
    "scenario_seeds",
    "traffic_scenarios",
    "TrafficScenario",
    "advanced_controllers",
    "advanced_controller_specs",
    "disturbances",
    "BangBang",
    "TowardNearest",
    "NoisyController",
    "Disturbance",
    "controller_from_spec",
    "controller_spec",
    "TraceSpec",
    "TraceResult",
    "run_trace",
]


@st.composite
def world_states(draw: st.DrawFn, lanes: int = 3, max_others: int = 6, lane_width_m: float = LANE_WIDTH_M,
                 max_speed_mps: float = 25.0) -> WorldState:
    """A world: the ego centred in some lane, then up to ``max_others`` vehicles in lanes of
    the layout, none overlapping the ego or each other (centres at least 7 m apart in a
    lane). Shrinks toward fewer vehicles, lane 0, lower speeds."""
    if lanes < 1 or max_others < 0 or max_speed_mps <= 0:
        raise InvalidInputError(f"world_states: expected lanes >= 1, max_others >= 0, max_speed > 0, got {lanes}, {max_others}, {max_speed_mps}")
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
        raise InvalidInputError(f"traffic_scenarios: expected 0 < density lo <= hi, 1 <= lanes lo <= hi, max_vehicles >= 0, "
                                f"got {density}, {lanes}, {max_vehicles}")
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


def scenario_seeds(densities: tuple[float, ...] = (1.0, 1.5, 2.0), max_seed: int = 10_000) -> st.SearchStrategy[tuple[float, int]]:
    """(density, seed) pairs of the Table II scenario; shrinks toward the first density, seed 0."""
    if not densities or any(d <= 0 for d in densities) or max_seed < 0:
        raise InvalidInputError(f"scenario_seeds: expected positive densities and max_seed >= 0, got {densities}, {max_seed}")
    return st.tuples(st.sampled_from(list(densities)), st.integers(0, max_seed))


_AC_KINDS = ("constant", "random", "bang-bang", "adversarial", "ppo", "ppo-noise", "orca-drive")


@st.composite
def advanced_controller_specs(draw: st.DrawFn, include: tuple[str, ...] = ("constant", "random", "bang-bang", "adversarial"),
                              ppo_weights: str | None = None) -> dict[str, Any]:
    """The spec dict of an AC (see :func:`advanced_controllers`)."""
    if not include or set(include) - set(_AC_KINDS):
        raise InvalidInputError(f"advanced_controllers: expected kinds among {list(_AC_KINDS)}, got {include!r}")
    kind = draw(st.sampled_from(list(include)))
    lim = ActuatorLimits()
    if kind == "constant":
        return {"kind": "constant", "name": "constant", "accel": draw(st.sampled_from([0.5, 5.0, -1.0])), "steering": 0.0}
    if kind == "random":
        return {"kind": "constant", "name": "random-constant", "accel": draw(st.floats(lim.accel_min_mps2, lim.accel_max_mps2)),
                "steering": draw(st.floats(-lim.steering_max_rad, lim.steering_max_rad))}
    if kind == "bang-bang":
        return {"kind": "bang-bang", "first": [5.0, draw(st.floats(-0.2, 0.2))], "second": [-5.0, draw(st.floats(-0.2, 0.2))],
                "every": draw(st.integers(1, 4))}
    if kind == "adversarial":
        return {"kind": "toward-nearest"}
    if kind == "orca-drive":
        return {"kind": "orca-drive"}
    ppo: dict[str, Any] = {"kind": "ppo"} if ppo_weights is None else {"kind": "ppo", "weights": str(ppo_weights)}
    if kind == "ppo":
        return ppo
    return {"kind": "noisy", "base": ppo, "width": [draw(st.floats(0.0, 3.0)), draw(st.floats(0.0, 0.2))],
            "seed": draw(st.integers(0, 2**16))}


@st.composite
def advanced_controllers(draw: st.DrawFn, include: tuple[str, ...] = ("constant", "random", "bang-bang", "adversarial"),
                         ppo_weights: str | None = None) -> Any:
    """An AC for the monitor. ``include`` names the kinds among ``constant``, ``random``,
    ``bang-bang``, ``adversarial`` (toward the nearest vehicle), ``ppo`` (the shipped weights,
    or ``ppo_weights``), ``ppo-noise`` (the PPO with bounded noise) and ``orca-drive``
    (ORCA-Drive as the AC too)."""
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


@dataclass(frozen=True)
class TraceSpec:
    """One trace: the Table II scenario (density, seed) — or, when ``world`` is given, exactly
    that world (``WorldState.to_dict``) on a road of ``lanes`` lanes (``env_from_world``) —,
    the AC as a spec dict, the disturbance, the horizon k and the number of decisions. JSON
    round-trip with :meth:`to_json` / :meth:`from_json`."""

    density: float
    seed: int
    advanced: dict[str, Any]
    disturbance: Disturbance = Disturbance()
    horizon_periods: int = 4
    decisions: int = 16
    world: dict[str, Any] | None = None
    lanes: int = 3
    monitored: bool = True  # False: the controller drives alone (no monitor, no BC)

    def to_json(self) -> str:
        import json

        d: dict[str, Any] = {"kind": "simplex-trace", "density": self.density, "seed": self.seed, "advanced": self.advanced,
                             "disturbance": self.disturbance.to_dict(), "horizon_periods": self.horizon_periods,
                             "decisions": self.decisions}
        if self.world is not None:
            d["world"], d["lanes"] = self.world, self.lanes
        if not self.monitored:
            d["monitored"] = False
        return json.dumps(d, separators=(",", ":"))

    @classmethod
    def from_json(cls, text: str) -> TraceSpec:
        import json

        try:
            d = json.loads(text)
        except json.JSONDecodeError as exc:
            raise InvalidInputError(f"TraceSpec.from_json: expected JSON, got {text[:60]!r}: {exc}") from None
        if not isinstance(d, dict) or d.get("kind") != "simplex-trace":
            raise InvalidInputError(f"TraceSpec.from_json: expected an object with kind 'simplex-trace', got {str(d)[:80]}")
        from rta.schemas import validate

        validate(d, "trace", "TraceSpec.from_json")
        return cls(float(d["density"]), int(d["seed"]), dict(d["advanced"]), Disturbance(**d.get("disturbance", {})),
                   int(d.get("horizon_periods", 4)), int(d.get("decisions", 16)), d.get("world"), int(d.get("lanes", 3)),
                   bool(d.get("monitored", True)))

    def replay_command(self) -> str:
        return f"simplex-drive replay '{self.to_json()}'"


@dataclass
class TraceResult:
    """What :func:`run_trace` saw: the modes, commands, sources and reasons of every decision,
    and every property violation found (empty when the trace is safe)."""

    spec: TraceSpec
    modes: list[str]
    commands: list[tuple[float, float]]
    sources: list[str]
    reasons: list[str]
    violations: list[str]
    collided: bool
    ego_caused: bool
    replay_modes: list[str]

    @property
    def ok(self) -> bool:
        return not self.violations


def _ac_reach(checker: Any, ac: Any, ws: WorldSet, command: tuple[float, float], k: int, params: Any) -> Any:
    """``R(s, AC, kΔt)``: the applied command for the first period, the AC's ``command_set``
    over the ego's reachable box and the other vehicles' predicted boxes for the later ones."""
    from reach import reach_bicycle

    def inputs(period: int, S: Any) -> Any:
        if period == 0:
            return Interval(list(command), list(command))
        h = S.interval_hull()
        others = ws.other_sets if getattr(ac, "command_set_ignores_world", False) else \
            checker.predicted_other_sets(ws, period * checker.backup.period_s)
        wsk = WorldSet(ws.nominal, Interval(h.lower, h.upper), others)
        return ac.input_set(S, wsk) if hasattr(ac, "input_set") else ac.command_set(wsk)

    return reach_bicycle(ws.ego_set, inputs, k, params=params)


def _collision(step: Any, violations: list[str]) -> tuple[bool, bool]:
    """Whether the ego collided in the closed-loop ``step`` and was responsible; a collision
    is recorded in ``violations``."""
    from rta.evaluation import _ego_caused

    if not step.collided:
        return False, False
    caused, other = _ego_caused(step.world, step.after)
    violations.append(f"t={step.after.time_s:.1f}: collision with vehicle {other} ({'ego' if caused else 'other'} responsible)")
    return True, caused


def _run_alone(spec: TraceSpec, env: Any, ac: Any, spec_: Any, lim: ActuatorLimits,
               violations: list[str], frames: Any = None) -> TraceResult:
    """The controller driving alone: its command (clipped to the actuator box, as highway-env
    does) every period; unsafe when the true state leaves phi_safe or the ego collides
    responsibly; a controller that raises or answers garbage is a violation (nothing falls
    back)."""

    from rta import closed_loop

    cmds: list[tuple[float, float]] = []
    collided = caused = False

    def decide(k: int, measured: WorldState) -> tuple[tuple[float, float], None] | None:
        try:
            a, s = (float(x) for x in ac.command(measured))
            if not (math.isfinite(a) and math.isfinite(s)):
                raise ValueError(f"non-finite command ({a}, {s})")
        except Exception as exc:
            violations.append(f"t={measured.time_s:.1f}: controller fault: {type(exc).__name__}: {exc}")
            return None
        return (min(max(a, lim.accel_min_mps2), lim.accel_max_mps2), min(max(s, -lim.steering_max_rad), lim.steering_max_rad)), None

    def before_step(k: int, world: WorldState, cmd: tuple[float, float], _d: Any) -> None:
        cmds.append(cmd)
        if frames is not None:
            frames.add(env, None, f"t={world.time_s:5.1f} s  alone  v={world.ego.speed_mps:4.1f} m/s  accel {cmd[0]:+.1f} m/s^2  "
                                  f"steering {cmd[1]:+.3f} rad", False)
        if not spec_.is_safe(world):
            violations.append(f"t={world.time_s:.1f}: s not in phi_safe: {spec_.explain(world).describe()}")

    for step in closed_loop.run(env, decide, spec.decisions, measure=spec.disturbance.measure, before_step=before_step, limits=lim):
        collided, caused = _collision(step, violations)
    n = len(cmds)
    return TraceResult(spec, ["alone"] * n, cmds, ["ac"] * n, [""] * n, violations, collided, caused, ["alone"] * n)


_RENDER = {"render_mode": "rgb_array", "offscreen_rendering": True, "screen_width": 900, "screen_height": 220, "scaling": 5.0,
           "centering_position": [0.35, 0.5]}


class _Frames:
    """Frames of a replayed trace for a GIF (``run_trace(..., gif=PATH)``)."""

    def __init__(self, path: Any) -> None:
        import os
        from pathlib import Path

        if os.environ.get("SDL_VIDEODRIVER") in (None, "dummy"):
            os.environ["SDL_VIDEODRIVER"] = "offscreen"
        self.path = Path(path)
        if self.path.suffix.lower() != ".gif":
            raise InvalidInputError(f"run_trace: expected a gif path ending in .gif, got {str(self.path)!r}")
        self.frames: list[Any] = []

    def add(self, env: Any, mode: str | None, label: str, with_sets: bool) -> None:
        from PIL import Image

        from rta.render import _frame

        img = Image.fromarray(np.asarray(env.render())).convert("RGB")
        self.frames.append(_frame(img, getattr(env.unwrapped.viewer, "sim_surface", None), mode, label, with_sets))

    def save(self) -> None:
        if self.frames:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            self.frames[0].save(self.path, save_all=True, append_images=self.frames[1:], duration=250, loop=0)


def run_trace(spec: TraceSpec, *, check_invariant: bool = True, gif: Any = None) -> TraceResult:
    """Run ``spec`` in highway-env behind the monitor (ORCA-Drive as BC) — or, with
    ``spec.monitored = False``, the controller alone — and check, at every
    decision and after the last step, Theorem 1's invariant on the true state — s ∈ phi_safe,
    and in AC, R(s, AC, kΔt) ⊆ phi_safe recomputed outside the monitor over the measured world
    set (the applied command, then the AC's command_set, for the monitor's k periods) —,
    that AC is kept only while its check passes, that no collision the ego is responsible for
    happens, and that a fresh monitor on the recorded (measured) worlds replays the modes."""
    from reach import BicycleParams
    from rta.controllers import OrcaDrive
    from rta.highway import make_env
    from rta.mode_manager import Mode
    from rta.monitor import RuntimeMonitor
    from rta.spec import SafetySpec

    spec_ = SafetySpec(lanes=spec.lanes)
    params = BicycleParams.table2(min_speed_mps=0.0, max_speed_mps=20.0)
    A = spec.disturbance.assumptions()
    if spec.world is not None:
        from rta.highway import env_from_world

        env = env_from_world(WorldState.from_dict(spec.world), lanes_count=spec.lanes, **(_RENDER if gif else {}))
    else:
        env = make_env(spec.density, seed=spec.seed, **(_RENDER if gif else {}))
    frames = _Frames(gif) if gif else None
    lim = ActuatorLimits()
    violations: list[str] = []
    modes: list[str] = []
    cmds: list[tuple[float, float]] = []
    sources: list[str] = []
    reasons: list[str] = []
    collided = caused = False
    try:
        spec.disturbance.install(env, A)
        ac = controller_from_spec(spec.advanced)
        monitor = RuntimeMonitor(ac, OrcaDrive(lanes=spec.lanes), spec=spec_, assumptions=A, horizon_periods=spec.horizon_periods)
        # the k-period reach is recomputed outside the deciding monitor, with a fresh AC (its
        # command_set) and a second monitor used only for the other vehicles' predicted boxes
        ac_check = controller_from_spec(spec.advanced)
        checker = RuntimeMonitor(ac_check, OrcaDrive(lanes=spec.lanes), spec=spec_, assumptions=A,
                                 horizon_periods=spec.horizon_periods)
        world = world_from_env(env)
        if not spec_.initial_state_ok(world).ok:
            violations.append(f"condition (1): s0 not in phi_safe: {spec_.initial_state_ok(world).describe()}")
        if not spec.monitored:
            res = _run_alone(spec, env, ac, spec_, lim, violations, frames)
            if frames is not None:
                frames.save()
            return res
        from rta import closed_loop

        def before_step(k: int, world: WorldState, cmd: tuple[float, float], d: Any) -> None:
            if frames is not None:
                frames.add(env, d.mode.value, f"t={world.time_s:5.1f} s  {d.mode.value}  [{d.source}]  v={world.ego.speed_mps:4.1f} m/s  "
                                              f"accel {d.command[0]:+.1f} m/s^2  steering {d.command[1]:+.3f} rad", True)

        for step in closed_loop.run(env, closed_loop.policy(monitor), spec.decisions, measure=spec.disturbance.measure,
                                    before_step=before_step, limits=lim):
            world, measured, d = step.world, step.measured, step.decision
            modes.append(d.mode.value)
            cmds.append((float(d.command[0]), float(d.command[1])))
            sources.append(str(d.source))
            reasons.append(str(d.reason))
            if check_invariant:
                if not spec_.is_safe(world):
                    violations.append(f"t={world.time_s:.1f}: s not in phi_safe: {spec_.explain(world).describe()}")
                if d.mode is Mode.AC:
                    ws = WorldSet.around(measured, position_m=A.position_error_m, heading_rad=A.heading_error_rad,
                                         speed_mps=A.speed_error_mps)
                    fp = _ac_reach(checker, ac_check, ws, d.command, spec.horizon_periods, params)
                    if not spec_.check(fp, ws, A).ok:
                        violations.append(f"t={world.time_s:.1f}: mode AC but R(s, AC, {spec.horizon_periods}dt) not in phi_safe")
                    if not d.verdicts.ac_reach_safe or d.verdicts.ac_fault:
                        violations.append(f"t={world.time_s:.1f}: mode AC although the AC check failed ({d.reason})")
            collided, caused = _collision(step, violations)
            world = step.after
        if check_invariant and not collided and not spec_.is_safe(world):  # the state after the last step
            violations.append(f"t={world.time_s:.1f} (after the last step): s not in phi_safe: {spec_.explain(world).describe()}")
        replay = RuntimeMonitor(controller_from_spec(spec.advanced), OrcaDrive(lanes=spec.lanes), spec=spec_, assumptions=A,
                                horizon_periods=spec.horizon_periods)
        replay_modes = [replay.decide(h.world).mode.value for h in monitor.history if h.world is not None]
        if replay_modes != modes:
            violations.append(f"replay differs: {modes} vs {replay_modes}")
        if frames is not None:
            frames.save()
    finally:
        env.close()
    return TraceResult(spec, modes, cmds, sources, reasons, violations, collided, caused, replay_modes)
