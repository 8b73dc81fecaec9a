"""One seeded episode of the Table I evaluation (:func:`run_episode`) and its record
(:class:`EpisodeRecord`), on the Table II scenario (``rta.make_env``):

* ``reached_target_lane``: at some step the ego's centre is inside the target lane
  (``|y - y_target| < lane_width / 2``) with its heading aligned (``|heading| < 0.1 rad``);
* ``collided``: the ego crashed (highway-env's ``crashed``), whoever caused it;
  ``ego_caused``: the spec's responsibility rules applied to the vehicle actually hit
  (:mod:`rta.eval.responsibility`), the ego moving backwards into anything included;
* ``avg_speed_mps``: the ego's mean speed over the steps;
* ``min_distance_m`` / ``avg_min_distance_m``: the centre-to-centre distance to the nearest
  other vehicle (as the paper), its minimum over the episode and its mean over the steps;
  ``min_gap_m`` / ``avg_min_gap_m``: the same for the footprint gap;
* ``decision_ms``: the controller's time per decision (median and 99th percentile);
* ``assumption_violations``: how many times an other vehicle's observed state left what the
  declared model predicted for it one period before (``rta.spec.premises``, run for every
  controller), plus the premises the start violates; ``outside_guarantee``: the episode had one,
  or started outside ``SafetySpec.initial_state_ok`` — the guarantees do not cover it;
* ``traffic_speed_mps``: the mean speed of the other vehicles on the road, averaged over the
  steps — the pace of the traffic the ego drives in (IDM vehicles with a desired speed of
  15 m/s, slowed by each other), context for ``avg_speed_mps``;
* ``speed_first20_mps``: the ego's mean speed over the first 40 decisions (20 s: the length
  of the paper's own episodes, the figure to set beside its Table I);
* for the monitor (a :class:`rta.monitor.Decision` per step), where the speed goes
  (:func:`rta.eval.metrics.speed_accounting`): ``extra["by_source"]``,
  ``extra["switch_reasons"]``, ``extra["speed_lost_after_switch_mps"]``.

The controller's optional parts are typed protocols (:mod:`rta.controllers.base`):
:class:`~rta.controllers.base.Resettable`, :class:`~rta.controllers.base.DrivesEnv`,
:class:`~rta.controllers.base.Summarising`; ``decide`` is read by the loop
(:func:`rta.closed_loop.policy`).
"""

from __future__ import annotations

import math
import traceback
from collections.abc import Callable
from typing import Any

import numpy as np

from rta.constants import LANE_WIDTH_M
from rta.controllers.base import ActuatorLimits, DrivesEnv, Resettable, Summarising
from rta.eval.metrics import speed_accounting
from rta.eval.record import EpisodeRecord, record_from_dict
from rta.eval.responsibility import ego_caused
from rta.highway.adapter import env_config, world_from_env
from rta.world import WorldState

__all__ = ["EpisodeRecord", "run_episode", "record_from_dict"]


def _nearest(world: WorldState) -> tuple[float, float]:
    ego = world.ego
    if not world.others:
        return math.inf, math.inf
    d = np.array([math.hypot(o.x_m - ego.x_m, o.y_m - ego.y_m) for o in world.others])
    i = int(np.argmin(d))
    near = np.argsort(d)[:3]
    gap = min(ego.gap_m(world.others[j]) for j in near)
    return float(d[i]), gap


def run_episode(
    controller: Any,
    density: float,
    seed: int,
    *,
    max_steps: int = 200,
    env_overrides: dict[str, Any] | None = None,
    step_hook: Callable[[int, WorldState, Any], None] | None = None,
) -> EpisodeRecord:
    """Run one seeded episode of the Table II scenario with ``controller`` driving.

    ``controller`` has ``command(world) -> (accel_mps2, steering_rad)``; a
    :class:`~rta.controllers.base.Resettable` is reset first, a
    :class:`~rta.controllers.base.DrivesEnv` attached to the environment; ``decide(world)`` is
    preferred where present (the monitor's decisions feed the speed accounting, ORCA-Drive's
    ``used_fallback`` the fallback steps).
    """
    from rta.highway import make_env
    from rta.monitor import Decision

    name = getattr(controller, "name", type(controller).__name__)
    rec = EpisodeRecord(controller=name, density=float(density), seed=int(seed))
    limits = ActuatorLimits()
    try:
        env = make_env(density, seed=seed, **(env_overrides or {}))
        if isinstance(controller, Resettable):
            controller.reset()
        if isinstance(controller, DrivesEnv) and controller.drives_env:
            controller.attach(env)  # it drives the ego inside highway-env (e.g. IDM/MOBIL)
        cfg = env_config(env)
        target = cfg.get("target_lane", 1)
        lane_w = LANE_WIDTH_M
        speeds, dists, gaps, dec_ms, env_ms, traffic = [], [], [], [], [], []
        sources: list[str] = []
        reasons: list[str] = []
        speed_at_decision: list[float] = []
        world = world_from_env(env)
        from rta.spec import Assumptions, SafetySpec, premises
        from rta.world import WorldSet

        spec, assumptions = SafetySpec(lanes=int(cfg.get("lanes_count", 3))), Assumptions()
        period_s = 1.0 / float(cfg.get("policy_frequency", 2))
        rec.initial_state_ok = spec.initial_state_ok(world).ok
        start_issues = premises.check_start(world)
        viol_log: list[dict[str, Any]] = [{"step": 0, **v.to_dict()} for v in start_issues]
        rec.assumption_violations = len(start_issues)
        expected = premises.expect(WorldSet.around(world), spec, assumptions, period_s)
        import rta.closed_loop as closed_loop

        seen: list[WorldState] = []  # the decisions so far (R3 reads where the ego entered a lane)
        for st in closed_loop.run(env, closed_loop.policy(controller), max_steps, limits=limits):
            k, world, new_world, cmd, dec = st.index, st.world, st.after, st.command, st.decision
            speed_at_decision.append(world.ego.speed_mps)
            if isinstance(dec, Decision):
                sources.append(str(dec.source))
                reasons.append(dec.why.label)
            elif dec is not None:  # ORCA-Drive's decision (OrcaDecision) says when it fell back
                rec.fallback_steps += int(bool(getattr(dec, "used_fallback", False)))
            dec_ms.append(st.decision_ms)
            env_ms.append(st.env_ms)
            # the runtime premise check, for every controller: each other vehicle against what the
            # declared model predicted one period ago
            found = premises.check(expected, new_world, spec)
            rec.assumption_violations = (rec.assumption_violations or 0) + len(found)
            viol_log += [{"step": k + 1, **v.to_dict()} for v in found][: max(0, 50 - len(viol_log))]
            expected = premises.expect(WorldSet.around(new_world), spec, assumptions, period_s)
            ego = new_world.ego
            speeds.append(ego.speed_mps)
            if new_world.others:
                traffic.append(float(np.mean([o.speed_mps for o in new_world.others])))
            d, g = _nearest(new_world)
            dists.append(d)
            gaps.append(g)
            if (
                not rec.reached_target_lane
                and abs(ego.y_m - target * lane_w) < lane_w / 2
                and abs(ego.heading_rad) < 0.1
            ):
                rec.reached_target_lane = True
                rec.target_lane_step = k + 1
            if step_hook is not None:
                step_hook(k, world, cmd)
            if st.collided:
                rec.collided = True
                rec.collision_step = k + 1
                rec.ego_caused, other = ego_caused(world, new_world, spec=spec, history=seen)
                rec.extra["collided_with"] = other
            seen.append(world)
            rec.steps = k + 1
        rec.avg_speed_mps = float(np.mean(speeds)) if speeds else float("nan")
        rec.speed_first20_mps = float(np.mean(speeds[:40])) if speeds else float("nan")
        if sources:
            rec.extra.update(speed_accounting(sources, reasons, speed_at_decision, speeds, labels=True))
        rec.traffic_speed_mps = float(np.mean(traffic)) if traffic else float("nan")
        fin = [x for x in dists if math.isfinite(x)]
        fing = [x for x in gaps if math.isfinite(x)]
        rec.min_distance_m = float(min(fin)) if fin else float("nan")
        rec.avg_min_distance_m = float(np.mean(fin)) if fin else float("nan")
        rec.min_gap_m = float(min(fing)) if fing else float("nan")
        rec.avg_min_gap_m = float(np.mean(fing)) if fing else float("nan")
        rec.decision_ms_median = float(np.median(dec_ms))
        rec.decision_ms_p99 = float(np.percentile(dec_ms, 99))
        rec.env_step_ms_median = float(np.median(env_ms))
        rec.extra["decision_ms_all"] = [round(x, 4) for x in dec_ms]
        rec.extra["assumption_violations"] = viol_log
        rec.outside_guarantee = rec.assumption_violations > 0 or not rec.initial_state_ok
        if isinstance(controller, Summarising):
            summ = controller.summary()
            rec.bc_active_ratio = summ["bc_active_ratio"]
            rec.switches = summ["switches"]
        env.close()
    except Exception as exc:  # recorded, never dropped
        rec.error = f"{type(exc).__name__}: {exc}\n{traceback.format_exc(limit=5)}"
    return rec
