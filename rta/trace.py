"""One trace format: a replayable closed-loop run, as data.

A :class:`Trace` names a start — the Table II scenario (``density``, ``seed``) or exactly a
given world (``world``, ``WorldState.to_dict``, on a road of ``lanes`` lanes) —, a controller
(a spec of :func:`rta.registry.controller_from_spec`), its ``role``, the disturbance
(:class:`~rta.highway.disturbance.Disturbance`: measurement errors, other vehicles braking
hard), the monitor's whole configuration (:data:`MONITOR_FIELDS`: the horizon ``k``, the
intervention — ``switch`` or ``filter`` —, ``bc_filter``, the progress rule's settings, the
filter's bisection steps, the plant's period and sub-steps; a file without them reads with
the defaults of :data:`MONITOR_DEFAULTS`) and the number of ``steps``:

* ``role="ac"``: the controller is the AC behind the monitor (ORCA-Drive as the BC); a
  property trace: at every decision Theorem 1's invariant on the true state (s ∈ phi_safe),
  and, recomputed outside the deciding monitor (a fresh checker monitor, with the decision's
  nested prediction ``Decision.prior``), what the decision's source relies on
  (:func:`check_decision`): the AC's own command (``ac``, either intervention) only while its
  check passed, with ``R(s, AC, kΔt) ⊆ phi_safe``; every applied command but the backup's
  (``ac``, ``ac-filtered``, ``orca-drive``, ``orca-filtered``, ``creep``) recoverable; a
  filtered AC command keeps the proposal's steering at no higher acceleration; each source
  one the configuration can produce. No collision, and a fresh monitor on the recorded worlds
  replays the modes and the sources;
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

import math
from dataclasses import replace
from typing import Any

import numpy as np

from reach import Interval
from rta.controllers.base import ActuatorLimits
from rta.highway.adapter import sim_surface, world_from_env
from rta.registry import controller_from_spec
from rta.trace_record import MONITOR_DEFAULTS, MONITOR_FIELDS, ROLES, Trace, TraceResult, plant_config
from rta.world import WorldSet, WorldState

__all__ = ["ROLES", "MONITOR_FIELDS", "MONITOR_DEFAULTS", "Trace", "TraceResult", "run_trace", "check_decision",
           "plant_config", "NeverAC", "with_violation"]


class NeverAC:
    """An AC that never answers (every decision is a fault): a monitor with it is its BC —
    the baseline guarded by the certified backup."""

    name = "never"
    command_set_ignores_world = True

    def command(self, world: WorldState) -> tuple[float, float]:
        raise RuntimeError("NeverAC: the BC drives")

    def command_set(self, world_set: WorldSet) -> Interval:
        return Interval([0.0, 0.0], [0.0, 0.0])


#: the sources each configuration can produce, beside ``ac``, ``orca-drive`` and ``backup``
def _allowed_sources(trace: Trace) -> set[str]:
    out = {"ac", "orca-drive", "backup"}
    if trace.intervention == "filter":
        out.add("ac-filtered")
    if trace.bc_filter or trace.progress_periods is not None:  # the progress rule filters ORCA-Drive's too
        out.add("orca-filtered")
    if trace.progress_periods is not None and trace.creep_accel_mps2 > 0.0:
        out.add("creep")
    return out


def check_decision(trace: Trace, checker: Any, ac: Any, d: Any, ws: WorldSet, params: Any = None) -> list[str]:
    """What one decision ``d`` of a monitor configured as ``trace`` relies on, recomputed outside
    the deciding monitor on ``checker`` (a :class:`~rta.certify.Certifier` of the same
    configuration, or a monitor whose certifier is used; ``ac``: a fresh AC for its ``command_set``;
    ``params``: unused, the certifier's bicycle is) at ``ws`` (the measured world set,
    with the decision's nested prediction ``d.prior``): the violations found (empty: none).

    * ``ac`` (either intervention): the AC check passed (no fault) and ``R(s, AC, kΔt) ⊆
      phi_safe`` (the applied command, then the AC's ``command_set``);
    * ``ac-filtered``: the proposal's steering at no higher acceleration (filter mode only);
    * every source but the backup's (``ac``, ``ac-filtered``, ``orca-drive``, ``orca-filtered``,
      ``creep``): the applied command is recoverable, ``R(R(s, u, Δt), BK, ∞) ⊆ phi_safe`` —
      the invariant every mode relies on (the backup's command drives only from a state the
      previous decision certified);
    * the source is one the configuration produces, the mode the source's (AC for ``ac`` and
      ``ac-filtered``, BC for the rest).
    """
    from rta.mode_manager import Mode

    cert = getattr(checker, "certifier", checker)
    t = f"t={ws.nominal.time_s:.1f}"
    src, cmd = str(d.source), (float(d.command[0]), float(d.command[1]))
    out: list[str] = []
    if src not in _allowed_sources(trace):
        out.append(f"{t}: source {src!r} from a monitor with intervention {trace.intervention!r}, bc_filter "
                   f"{trace.bc_filter}, progress_periods {trace.progress_periods}")
    if (d.mode is Mode.AC) != (src in ("ac", "ac-filtered")):
        out.append(f"{t}: mode {d.mode.value} with source {src!r}")
    ws = replace(ws, prior=d.prior)  # the others bounded as the decision had them (premises.Prior)
    if src == "ac":
        if not d.verdicts.ac_reach_safe or d.verdicts.ac_fault:
            out.append(f"{t}: the AC's command applied although the AC check failed ({d.reason})")
        k = trace.horizon_periods
        fp = cert.ac_horizon_flowpipe(ws, ac, cmd, k)
        v = cert.spec.check(fp, ws, cert.assumptions)
        if not v.ok:
            out.append(f"{t}: the AC's command applied but R(s, AC, {k}dt) not in phi_safe: {v.describe()}")
    if src == "ac-filtered":
        prop = d.ac_proposal
        if prop is None or abs(float(prop[1]) - cmd[1]) > 1e-9 or cmd[0] > float(prop[0]) + 1e-9:
            out.append(f"{t}: filtered command {cmd} is not the proposal {prop}'s steering at a lower acceleration")
    if src != "backup":
        ok, v, _ = cert.recoverable(ws, cmd)
        if not ok:
            why = v.describe() if v.violation else "the backup does not stop within its horizon"
            out.append(f"{t}: {src}'s command ({cmd[0]:.3f}, {cmd[1]:.4f}) applied but not recoverable: {why}")
    return out


def _collision(step: Any, history: Any = ()) -> tuple[bool, bool, str]:
    """Whether the ego collided in the closed-loop ``step``, whether it was responsible, and
    the description (``history``: the earlier decisions' worlds, oldest first)."""
    from rta.eval.responsibility import ego_caused

    if not step.collided:
        return False, False, ""
    caused, other = ego_caused(step.world, step.after, history=history)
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
    # one policy period of reaction (Table II's 0.5 s unless the trace's plant says otherwise)
    spec_ = SafetySpec(lanes=trace.lanes, reaction_s=trace.period_s)
    A = trace.disturbance.assumptions()
    render = {**(_RENDER if gif else {}), **trace.plant_overrides()}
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
    mon = RuntimeMonitor(NeverAC(), ctrl, spec=spec_, assumptions=A, **trace.monitor_kwargs()) \
        if trace.role == "guarded" else None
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
    from rta.backup import BrakeInLane
    from rta.certify import Certifier
    from rta.controllers import OrcaDrive
    from rta.monitor import RuntimeMonitor

    params = BicycleParams.table2(min_speed_mps=0.0, max_speed_mps=20.0)
    lim = ActuatorLimits()
    violations: list[str] = []
    modes: list[str] = []
    cmds: list[tuple[float, float]] = []
    sources: list[str] = []
    reasons: list[str] = []
    collided = caused = False
    cfg = trace.monitor_kwargs()

    def orca() -> Any:
        return OrcaDrive(lanes=trace.lanes, period_s=trace.period_s, substeps=trace.substeps)

    ac = controller_from_spec(trace.controller)
    monitor = RuntimeMonitor(ac, orca(), spec=spec_, assumptions=A, **cfg)
    # what each decision relies on is recomputed outside the deciding monitor (check_decision),
    # with a fresh AC (its command_set) and a certifier of the same configuration
    ac_check = controller_from_spec(trace.controller)
    checker = Certifier(spec_, A, params, BrakeInLane(period_s=float(trace.period_s)), int(trace.substeps))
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
            ws = WorldSet.around(measured, position_m=A.position_error_m, heading_rad=A.heading_error_rad,
                                 speed_mps=A.speed_error_mps)
            # check_decision bounds the others as the decision had them: its prediction nested in
            # the certificate in force (premises.Prior, whose soundness the premise check carries)
            violations.extend(check_decision(trace, checker, ac_check, d, ws, params))
        collided, caused, what = _collision(step, seen)
        if collided:
            violations.append(what)
        seen.append(world)
        world = step.after
    if check_invariant and not collided and not spec_.is_safe(world):  # the state after the last step
        violations.append(
            f"t={world.time_s:.1f} (after the last step): s not in phi_safe: {spec_.explain(world).describe()}"
        )
    replay = RuntimeMonitor(controller_from_spec(trace.controller), orca(), spec=spec_, assumptions=A, **cfg)
    replayed = [replay.decide(h.world) for h in monitor.history if h.world is not None]
    replay_modes = [r.mode.value for r in replayed]
    if replay_modes != modes:
        violations.append(f"replay differs: {modes} vs {replay_modes}")
    elif [r.source for r in replayed] != sources:
        violations.append(f"replay's sources differ: {sources} vs {[r.source for r in replayed]}")
    return TraceResult(trace, modes, cmds, sources, reasons, violations, collided, caused, replay_modes, n)


def with_violation(trace: Trace, result: TraceResult) -> Trace:
    """``trace`` with what ``result`` saw as its ``violation`` (a counterexample's record)."""
    return replace(trace, violation=result.why)
