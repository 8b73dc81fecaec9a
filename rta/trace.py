"""One trace format: a replayable closed-loop run, as data.

A :class:`Trace` names a start — the Table II scenario (``density``, ``seed``) or exactly a
given world (``world``, ``WorldState.to_dict``, on a road of ``lanes`` lanes) —, a controller
(a spec of :func:`rta.registry.controller_from_spec`), its ``role``, the disturbance
(:class:`~rta.highway.disturbance.Disturbance`: measurement errors, other vehicles braking
hard), the monitor's horizon ``k`` and the number of ``steps``:

* ``role="ac"``: the controller is the AC behind the monitor (ORCA-Drive as the BC); a
  property trace: at every decision Theorem 1's invariant on the true state (s ∈ phi_safe,
  and in AC ``R(s, AC, kΔt) ⊆ phi_safe`` recomputed outside the monitor), AC kept only while
  its check passes, no collision, and a fresh monitor on the recorded worlds replays the modes;
* ``role="guarded"``: the controller is the BC guarded by the certified backup (the monitor
  with an AC that never answers: the composite BC of PO3);
* ``role="alone"``: the controller drives alone (no monitor, nothing falls back).

For ``guarded`` and ``alone`` the run stops at the first violation — the true state leaves
phi_safe (rules R1, R2 with the responsibility of vehicles behind), the ego collides and is
responsible, or (alone) the controller raises or answers garbage; ``first_command`` is
applied in the first period instead (an AC's proposal, PO4), ``obligation`` and
``violation`` say where a counterexample came from and what its run saw.

JSON with ``kind: "trace"`` (:meth:`Trace.to_json`, schema ``docs/schemas/trace.schema.json``);
:meth:`Trace.from_json` also reads the two earlier formats (``simplex-trace`` of the property
tests, ``controller-trace`` of the proof obligations' counterexamples). :func:`run_trace` runs
any trace; ``simplex-drive replay TRACE`` replays one from the command line. Nothing here
needs hypothesis.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from reach import Interval
from reach.errors import InvalidInputError
from rta.controllers.base import ActuatorLimits
from rta.highway.adapter import sim_surface, world_from_env
from rta.highway.disturbance import Disturbance
from rta.registry import controller_from_spec
from rta.world import WorldSet, WorldState

__all__ = ["ROLES", "Trace", "TraceResult", "run_trace", "NeverAC"]

ROLES = ("ac", "guarded", "alone")


@dataclass(frozen=True)
class Trace:
    """One replayable run (see the module docstring). JSON round-trip with :meth:`to_json` /
    :meth:`from_json`."""

    controller: dict[str, Any]
    role: str = "ac"
    density: float = 1.5
    seed: int = 0
    world: dict[str, Any] | None = None
    lanes: int = 3
    disturbance: Disturbance = field(default_factory=Disturbance)
    horizon_periods: int = 4
    steps: int = 16
    first_command: tuple[float, float] | None = None
    obligation: str = ""
    violation: str = ""

    def __post_init__(self) -> None:
        if self.role not in ROLES:
            raise InvalidInputError(f"Trace: expected role one of {list(ROLES)}, got {self.role!r}")
        if not isinstance(self.controller, dict):
            raise InvalidInputError(f"Trace: expected controller a spec dict, got {type(self.controller).__name__}")
        if not isinstance(self.disturbance, Disturbance):
            raise InvalidInputError(f"Trace: expected disturbance a Disturbance, got {type(self.disturbance).__name__}")
        if self.first_command is not None and self.role == "ac":
            raise InvalidInputError(
                "Trace: expected no first_command with role 'ac' (the monitor decides every period)"
            )
        for name in ("steps", "horizon_periods", "lanes"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or v < 1:
                raise InvalidInputError(f"Trace: expected {name} an int >= 1, got {v!r}")

    def to_dict(self) -> dict[str, Any]:
        d: dict[str, Any] = {"kind": "trace", "role": self.role, "controller": self.controller}
        if self.world is None:
            d["density"], d["seed"] = self.density, self.seed
        else:
            d["world"], d["lanes"] = self.world, self.lanes
        d["disturbance"] = self.disturbance.to_dict()
        d["horizon_periods"], d["steps"] = self.horizon_periods, self.steps
        if self.first_command is not None:
            d["first_command"] = list(self.first_command)
        for k in ("obligation", "violation"):
            if getattr(self, k):
                d[k] = getattr(self, k)
        return d

    def to_json(self) -> str:
        return json.dumps(self.to_dict(), separators=(",", ":"))

    @classmethod
    def from_json(cls, text: str) -> Trace:
        try:
            d = json.loads(text)
        except json.JSONDecodeError as exc:
            raise InvalidInputError(f"Trace.from_json: expected JSON, got {text[:60]!r}: {exc}") from None
        return cls.from_dict(d)

    @classmethod
    def from_dict(cls, d: Any) -> Trace:
        """A trace from its dict: ``kind`` ``trace``, or the earlier ``simplex-trace`` and
        ``controller-trace`` (validated against their schemas, then converted)."""
        from rta.schemas import validate

        kind = d.get("kind") if isinstance(d, dict) else None
        if kind not in ("trace", "simplex-trace", "controller-trace"):
            got = str(d)[:80] if isinstance(d, dict) else type(d).__name__
            raise InvalidInputError(f"Trace.from_dict: expected an object with kind 'trace' (or the earlier "
                                    f"'simplex-trace' / 'controller-trace'), got {got}")
        validate(d, kind, "Trace")
        try:
            first = d.get("first_command")
            first_cmd = None if first is None else (float(first[0]), float(first[1]))
            if kind == "simplex-trace":
                return cls(
                    dict(d["advanced"]),
                    "ac" if d.get("monitored", True) else "alone",
                    float(d["density"]),
                    int(d["seed"]),
                    d.get("world"),
                    int(d.get("lanes", 3)),
                    Disturbance(**d.get("disturbance", {})),
                    int(d.get("horizon_periods", 4)),
                    int(d.get("decisions", 16)),
                )
            if kind == "controller-trace":
                return cls(
                    dict(d["controller"]),
                    "guarded" if d.get("guarded", True) else "alone",
                    world=dict(d["world"]),
                    disturbance=Disturbance(**d.get("disturbance", {})),
                    steps=int(d.get("steps", 20)),
                    first_command=first_cmd,
                    obligation=str(d.get("obligation", "")),
                    violation=str(d.get("violation", "")),
                )
            return cls(
                dict(d["controller"]),
                str(d.get("role", "ac")),
                float(d.get("density", 1.5)),
                int(d.get("seed", 0)),
                d.get("world"),
                int(d.get("lanes", 3)),
                Disturbance(**d.get("disturbance", {})),
                int(d.get("horizon_periods", 4)),
                int(d.get("steps", 16)),
                first_cmd,
                str(d.get("obligation", "")),
                str(d.get("violation", "")),
            )
        except (TypeError, ValueError, IndexError) as exc:
            raise InvalidInputError(f"Trace: a field has the wrong type: {exc}") from None

    def replay_command(self) -> str:
        return f"simplex-drive replay '{self.to_json()}'"

    def describe(self) -> str:
        start = f"density {self.density}, seed {self.seed}" if self.world is None else "a given world"
        who = {
            "ac": f"AC {self.controller}, k = {self.horizon_periods}",
            "guarded": f"controller {self.controller} guarded by the backup",
            "alone": f"controller {self.controller} alone",
        }
        return (f"{self.obligation + ': ' if self.obligation else ''}{start}, {who[self.role]}, {self.steps} steps, "
                f"disturbance {self.disturbance.to_dict()}")


@dataclass
class TraceResult:
    """What :func:`run_trace` saw: the modes, commands, sources and reasons of every decision,
    every violation found (empty when the trace is safe; ``guarded`` and ``alone`` stop at
    the first), whether the ego collided (and was responsible), the replayed modes (``ac``),
    and the number of steps run."""

    trace: Trace
    modes: list[str]
    commands: list[tuple[float, float]]
    sources: list[str]
    reasons: list[str]
    violations: list[str]
    collided: bool
    ego_caused: bool
    replay_modes: list[str]
    steps: int = 0
    error: Exception | None = None  # alone: what the controller raised (also a violation)

    @property
    def ok(self) -> bool:
        return not self.violations

    @property
    def why(self) -> str:
        return self.violations[0] if self.violations else "safe"


class NeverAC:
    """An AC that never answers (every decision is a fault): a monitor with it is its BC —
    the baseline guarded by the certified backup."""

    name = "never"
    command_set_ignores_world = True

    def command(self, world: WorldState) -> tuple[float, float]:
        raise RuntimeError("NeverAC: the BC drives")

    def command_set(self, world_set: WorldSet) -> Interval:
        return Interval([0.0, 0.0], [0.0, 0.0])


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


def _collision(step: Any, history: Any = ()) -> tuple[bool, bool, str]:
    """Whether the ego collided in the closed-loop ``step``, whether it was responsible, and
    the description (``history``: the earlier decisions' worlds, oldest first)."""
    from rta.evaluation import _ego_caused

    if not step.collided:
        return False, False, ""
    caused, other = _ego_caused(step.world, step.after, history=history)
    return (
        True,
        caused,
        f"t={step.after.time_s:.1f}s: collision with vehicle {other} ({'ego' if caused else 'other'} responsible)",
    )


_RENDER = {
    "render_mode": "rgb_array",
    "offscreen_rendering": True,
    "screen_width": 900,
    "screen_height": 220,
    "scaling": 5.0,
    "centering_position": [0.35, 0.5],
}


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
        self.frames.append(_frame(img, sim_surface(env), mode, label, with_sets))

    def save(self) -> None:
        if self.frames:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            self.frames[0].save(self.path, save_all=True, append_images=self.frames[1:], duration=250, loop=0)


def run_trace(trace: Trace, *, check_invariant: bool = True, gif: Any = None) -> TraceResult:
    """Run ``trace`` in highway-env (see the module docstring for what each role checks);
    ``gif``: a path to write the replay's frames to."""
    from rta.highway import env_from_world, make_env
    from rta.spec import SafetySpec

    if not isinstance(trace, Trace):
        raise InvalidInputError(f"run_trace: expected an rta.trace.Trace, got {type(trace).__name__}")
    spec_ = SafetySpec(lanes=trace.lanes)
    A = trace.disturbance.assumptions()
    render = _RENDER if gif else {}
    if trace.world is not None:
        env = env_from_world(WorldState.from_dict(trace.world), lanes_count=trace.lanes, **render)
    else:
        env = make_env(trace.density, seed=trace.seed, **render)
    frames = _Frames(gif) if gif else None
    try:
        trace.disturbance.install(env, A)
        if trace.role == "ac":
            res = _run_monitored(trace, env, spec_, A, frames, check_invariant)
        else:
            res = _run_controller(trace, env, spec_, A, frames)
        if frames is not None:
            frames.save()
        return res
    finally:
        env.close()


def _run_controller(trace: Trace, env: Any, spec_: Any, A: Any, frames: Any) -> TraceResult:
    """``guarded`` and ``alone``: stop at the first violation."""
    from rta import closed_loop
    from rta.monitor import RuntimeMonitor

    ctrl = controller_from_spec(trace.controller)
    mon = RuntimeMonitor(NeverAC(), ctrl, spec=spec_, assumptions=A) if trace.role == "guarded" else None
    modes: list[str] = []
    cmds: list[tuple[float, float]] = []
    sources: list[str] = []
    reasons: list[str] = []
    violations: list[str] = []
    errors: list[Exception] = []

    def decide(k: int, measured: WorldState) -> tuple[tuple[float, float], Any] | None:
        if k == 0 and trace.first_command is not None:
            cmd, mode, src, why = trace.first_command, "first", "first", "the trace's first command"
        elif mon is not None:
            d = mon.decide(measured)
            cmd, mode, src, why = d.command, d.mode.value, d.source, d.reason
        else:
            try:
                a, s = (float(x) for x in ctrl.command(measured))
                if not (math.isfinite(a) and math.isfinite(s)):
                    raise ValueError(f"non-finite command ({a}, {s})")
            except Exception as exc:
                violations.append(f"t={measured.time_s:.1f}s: controller fault: {type(exc).__name__}: {exc}")
                errors.append(exc)
                return None
            cmd, mode, src, why = (a, s), "alone", "controller", ""
        modes.append(mode)
        cmds.append((float(cmd[0]), float(cmd[1])))
        sources.append(src)
        reasons.append(why)
        return cmd, None

    def before_step(k: int, world: WorldState, cmd: tuple[float, float], _d: Any) -> None:
        if frames is not None:
            frames.add(
                env,
                None,
                f"t={world.time_s:5.1f} s  {trace.role}  [{sources[-1]}]  v={world.ego.speed_mps:4.1f} m/s  "
                f"accel {cmd[0]:+.1f} m/s^2  steering {cmd[1]:+.3f} rad",
                False,
            )

    def unsafe(world: WorldState) -> bool:
        if spec_.is_safe(world):
            return False
        violations.append(f"t={world.time_s:.1f}s: {spec_.explain(world).describe()}")
        return True

    collided = caused = False
    n = 0
    seen: list[WorldState] = []
    if not unsafe(world_from_env(env)):
        for step in closed_loop.run(
            env, decide, trace.steps, measure=trace.disturbance.measure, before_step=before_step
        ):
            n = step.index + 1
            collided, caused, what = _collision(step, seen)
            seen.append(step.world)
            if collided:
                if caused:
                    violations.append(what)
                break
            if unsafe(step.after):
                break
    return TraceResult(
        trace, modes, cmds, sources, reasons, violations, collided, caused, [], n, errors[0] if errors else None
    )


def _run_monitored(trace: Trace, env: Any, spec_: Any, A: Any, frames: Any, check_invariant: bool) -> TraceResult:
    """``ac``: behind the monitor, Theorem 1's properties at every decision."""
    from reach import BicycleParams
    from rta import closed_loop
    from rta.controllers import OrcaDrive
    from rta.mode_manager import Mode
    from rta.monitor import RuntimeMonitor

    params = BicycleParams.table2(min_speed_mps=0.0, max_speed_mps=20.0)
    lim = ActuatorLimits()
    violations: list[str] = []
    modes: list[str] = []
    cmds: list[tuple[float, float]] = []
    sources: list[str] = []
    reasons: list[str] = []
    collided = caused = False
    k = trace.horizon_periods
    ac = controller_from_spec(trace.controller)
    monitor = RuntimeMonitor(ac, OrcaDrive(lanes=trace.lanes), spec=spec_, assumptions=A, horizon_periods=k)
    # the k-period reach is recomputed outside the deciding monitor, with a fresh AC (its
    # command_set) and a second monitor used only for the other vehicles' predicted boxes
    ac_check = controller_from_spec(trace.controller)
    checker = RuntimeMonitor(ac_check, OrcaDrive(lanes=trace.lanes), spec=spec_, assumptions=A, horizon_periods=k)
    world = world_from_env(env)
    if not spec_.initial_state_ok(world).ok:
        violations.append(f"condition (1): s0 not in phi_safe: {spec_.initial_state_ok(world).describe()}")

    def before_step(i: int, world: WorldState, cmd: tuple[float, float], d: Any) -> None:
        if frames is not None:
            frames.add(
                env,
                d.mode.value,
                f"t={world.time_s:5.1f} s  {d.mode.value}  [{d.source}]  v={world.ego.speed_mps:4.1f} m/s  "
                f"accel {d.command[0]:+.1f} m/s^2  steering {d.command[1]:+.3f} rad",
                True,
            )

    n = 0
    seen: list[WorldState] = []
    for step in closed_loop.run(env, closed_loop.policy(monitor), trace.steps, measure=trace.disturbance.measure,
                                before_step=before_step, limits=lim):
        n = step.index + 1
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
                # the others bounded as the decision had them: its prediction nested in the
                # certificate in force (premises.Prior, whose soundness the premise check carries)
                ws = replace(ws, prior=d.prior)
                fp = _ac_reach(checker, ac_check, ws, d.command, k, params)
                if not spec_.check(fp, ws, A).ok:
                    violations.append(f"t={world.time_s:.1f}: mode AC but R(s, AC, {k}dt) not in phi_safe")
                if not d.verdicts.ac_reach_safe or d.verdicts.ac_fault:
                    violations.append(f"t={world.time_s:.1f}: mode AC although the AC check failed ({d.reason})")
        collided, caused, what = _collision(step, seen)
        if collided:
            violations.append(what)
        seen.append(world)
        world = step.after
    if check_invariant and not collided and not spec_.is_safe(world):  # the state after the last step
        violations.append(
            f"t={world.time_s:.1f} (after the last step): s not in phi_safe: {spec_.explain(world).describe()}"
        )
    replay = RuntimeMonitor(
        controller_from_spec(trace.controller),
        OrcaDrive(lanes=trace.lanes),
        spec=spec_,
        assumptions=A,
        horizon_periods=k,
    )
    replay_modes = [replay.decide(h.world).mode.value for h in monitor.history if h.world is not None]
    if replay_modes != modes:
        violations.append(f"replay differs: {modes} vs {replay_modes}")
    return TraceResult(trace, modes, cmds, sources, reasons, violations, collided, caused, replay_modes, n)


def with_violation(trace: Trace, result: TraceResult) -> Trace:
    """``trace`` with what ``result`` saw as its ``violation`` (a counterexample's record)."""
    return replace(trace, violation=result.why)
