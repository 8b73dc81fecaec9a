"""Episodes and metrics of the Table I evaluation, defined once.

Per episode (:class:`EpisodeRecord`), on the Table II scenario (``rta.make_env``):

* ``reached_target_lane``: at some step the ego's centre is inside the target lane
  (``|y - y_target| < lane_width / 2``) with its heading aligned (``|heading| < 0.1 rad``);
* ``collided``: the ego crashed (highway-env's ``crashed``), whoever caused it;
  ``ego_caused``: the spec's responsibility rules applied to the vehicle actually hit
  (footprint contact, :func:`_ego_caused`): R2 for a vehicle ahead or beside (off-centre and
  reversing ones included) unless the ego stood or kept its lane band while the other moved
  into it, R3 at the ego's entry into the follower's lane;
* ``avg_speed_mps``: the ego's mean speed over the steps;
* ``min_distance_m`` / ``avg_min_distance_m``: the centre-to-centre distance to the nearest
  other vehicle (as the paper), its minimum over the episode and its mean over the steps;
  ``min_gap_m`` / ``avg_min_gap_m``: the same for the footprint gap;
* ``decision_ms``: the controller's time per decision (median and 99th percentile);
* ``assumption_violations``: how many times an other vehicle's observed state left what the
  declared model predicted for it one period before (``rta.spec.premises``, run for every
  controller), plus the premises the start violates; ``outside_guarantee``: the episode had one,
  or started outside ``SafetySpec.initial_state_ok`` — the guarantees do not cover it;
* ``ego_caused`` also counts the ego moving backwards into anything (slower than
  ``-REVERSING_MPS``: a float residue of a stop is standing);
* ``traffic_speed_mps``: the mean speed of the other vehicles on the road, averaged over the
  steps — the pace of the traffic the ego drives in (IDM vehicles with a desired speed of
  15 m/s, slowed by each other), context for ``avg_speed_mps``;
* ``speed_first20_mps``: the ego's mean speed over the first 40 decisions (20 s: the length
  of the paper's own episodes, the figure to set beside its Table I);
* for the monitor (``decide`` returning a decision with ``source`` and ``reason``), where the
  speed goes: ``extra["by_source"]`` (steps and mean speed per source: ``ac``,
  ``ac-filtered``, ``orca-drive``, ``backup``), ``extra["switch_reasons"]`` (why the AC lost
  control, by count), ``extra["speed_lost_after_switch_mps"]`` (the mean of the ego's speed
  at a switch away from the AC less its speed 2 s later).

Aggregates (:func:`aggregate`): rates over episodes, and the means over episodes of the
per-episode figures (the paper averages its 50 runs). No episode is dropped: one that raised
is recorded with its error and counted as failed in every rate.
"""

from __future__ import annotations

import math
import traceback
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np

from reach.errors import InvalidInputError
from rta.constants import LANE_WIDTH_M
from rta.controllers.base import ActuatorLimits
from rta.highway.adapter import env_config, world_from_env
from rta.registry import ADVANCED
from rta.registry import BUILTINS as CONTROLLERS  # one registry (the old name)
from rta.world import VehicleState, WorldState

__all__ = ["EpisodeRecord", "run_episode", "aggregate", "CONTROLLERS", "ADVANCED", "make_controller"]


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


def _nearest(world: WorldState) -> tuple[float, float]:
    ego = world.ego
    if not world.others:
        return math.inf, math.inf
    d = np.array([math.hypot(o.x_m - ego.x_m, o.y_m - ego.y_m) for o in world.others])
    i = int(np.argmin(d))
    near = np.argsort(d)[:3]
    gap = min(ego.gap_m(world.others[j]) for j in near)
    return float(d[i]), gap


#: a speed below ``-REVERSING_MPS`` is moving backwards, ``|v| <= REVERSING_MPS`` is standing: a
#: float that should be 0 (the ego reads -7e-19 m/s after the backup's stop) is neither sign
REVERSING_MPS = 1e-6
#: a crashed vehicle whose footprint is within this of the ego's after the step touched it
#: (highway-env's impact separates the two footprints to about touching)
_TOUCH_M = 1.0
_EPS_M = 1e-6


def _y_extent(v: VehicleState) -> tuple[float, float]:
    ys = v.corners()[:, 1]
    return float(ys.min()), float(ys.max())


def _x_extent(v: VehicleState) -> tuple[float, float]:
    xs = v.corners()[:, 0]
    return float(xs.min()), float(xs.max())


def _lanes(v: VehicleState, spec: Any) -> set[int]:
    """The lanes ``v``'s footprint overlaps."""
    return spec.lanes_covered(*_y_extent(v))


def _counterpart(world: WorldState, i: int, ref: VehicleState) -> VehicleState | None:
    """Vehicle ``i`` of a later world (``ref``) in ``world``: by its ``vehicle_id`` where both
    carry one, else by index (highway-env keeps ``road.vehicles`` in order)."""
    vid = getattr(ref, "vehicle_id", -1)
    if vid is not None and vid >= 0:
        for o in world.others:
            if getattr(o, "vehicle_id", -1) == vid:
                return o
    return world.others[i] if i < len(world.others) else None


def _vehicle_hit(before: WorldState, after: WorldState) -> int | None:
    """The vehicle the ego hit: the crashed one (at ``after``) whose footprint is nearest the
    ego's, among those touching it, a newly crashed one before one crashed already at
    ``before`` (standing crashed and untouched, it is not the one hit)."""
    crashed = [i for i, o in enumerate(after.others) if o.crashed]
    if not crashed:
        return None
    gap = {i: after.ego.gap_m(after.others[i]) for i in crashed}
    new = [i for i in crashed if not getattr(_counterpart(before, i, after.others[i]), "crashed", False)]
    touching = [i for i in crashed if gap[i] <= _TOUCH_M]
    pool = [i for i in new if i in touching] or touching or new or crashed
    return min(pool, key=lambda i: (gap[i], i))


def _ahead_or_beside_caused(e0: VehicleState, e1: VehicleState, o0: VehicleState, o1: VehicleState,
                            spec: Any) -> bool:
    """R2 for a vehicle whose front was not behind the ego's rear at the decision: the ego is
    responsible (off-centre, lane-changing and reversing leaders and vehicles beside included),
    unless it stood (the other backed or turned into it) or kept its lane band while the other
    moved into it: a vehicle outside the band at the decision that entered it within the step,
    or, side by side, the one of the two that moved more toward the other."""
    if abs(e1.speed_mps) <= REVERSING_MPS:
        return False
    c = spec.lane_center(spec.lane_of(e0.y_m))
    lo, hi = c - spec.lane_width_m / 2, c + spec.lane_width_m / 2
    ey0 = _y_extent(e0)
    s = 1.0 if o0.y_m >= e0.y_m else -1.0  # the other's side
    edge1 = _y_extent(e1)[1] if s > 0 else _y_extent(e1)[0]  # the ego's edge on that side
    in_band = ey0[0] >= lo - _EPS_M and ey0[1] <= hi + _EPS_M and s * (edge1 - c) <= spec.lane_width_m / 2 + _EPS_M
    if not in_band:
        return True  # the ego left its lane band (or was not in one): R2
    oy0 = _y_extent(o0)
    outside0 = oy0[0] >= hi - _EPS_M or oy0[1] <= lo + _EPS_M
    oy1 = _y_extent(o1)
    inside1 = oy1[0] < hi and oy1[1] > lo
    if outside0 and inside1:
        return False  # it turned into the lane-keeping ego's band within the step
    ox0, ex0 = _x_extent(o0), _x_extent(e0)
    beside = ox0[0] < ex0[1] and ex0[0] < ox0[1]
    if beside:
        d_e = s * (e1.y_m - e0.y_m)  # lateral motion toward each other over the step
        d_o = -s * (o1.y_m - o0.y_m)
        return not d_o > d_e + _EPS_M
    return True


def _follower_caused(seq: list[WorldState], i: int, spec: Any) -> bool:
    """R3 for a vehicle whose front was behind the ego's rear at the decision (``seq[-2]``;
    ``seq[-1]`` is the world after the step, the earlier ones the episode's decisions, oldest
    first): for each lane the two share after the step, the ego's entry into it (the last
    decision at which it did not occupy the lane; none seen: a lane it already occupies, the
    follower is responsible). The follower in that lane at the decision before the entry
    needed ``spec.follower_gap_required_m(v_f, v_e)`` behind the ego's rear then; less: the
    ego cut in, responsible. A follower that changed into the lane later is responsible."""
    e1, o1 = seq[-1].ego, seq[-1].others[i]
    shared = _lanes(e1, spec) & _lanes(o1, spec)
    for lane in sorted(shared):
        m = len(seq) - 1
        while m > 0 and lane in _lanes(seq[m - 1].ego, spec):
            m -= 1
        if m == 0:
            continue  # occupied by the ego in every world known: the follower is responsible
        w = seq[m - 1]
        f = _counterpart(w, i, o1)
        if f is None or lane not in _lanes(f, spec):
            continue  # the follower came into the lane after the ego
        gap = (w.ego.x_m - w.ego.length_m / 2) - (f.x_m + f.length_m / 2)
        if gap < spec.follower_gap_required_m(f.speed_mps, w.ego.speed_mps):
            return True
    return False


def _ego_caused(before: WorldState, after: WorldState, *, spec: Any = None,
                history: Sequence[WorldState] = ()) -> tuple[bool, int | None]:
    """Which vehicle the ego hit in the step from ``before`` to ``after``, and whether the
    ego is responsible for the collision under the spec's rules (``rta.spec.safety``).

    The vehicle hit: the crashed one whose footprint touches the ego's at ``after``, the
    nearest, newly crashed before crashed already (:func:`_vehicle_hit`); ``None`` (and
    responsible) when no other vehicle crashed. Then, in order:

    * the ego moving backwards (``speed < -REVERSING_MPS`` before or after) is responsible;
    * R2, the vehicle's front not behind the ego's rear at ``before``
      (:func:`_ahead_or_beside_caused`): the ego is responsible, unless it stood or kept its
      lane band while the other moved into it;
    * R3, the vehicle behind (:func:`_follower_caused`): the ego is responsible when it entered
      the lane they share without the follower's RSS gap at the entry, judged at the decision
      before it (``before`` when it entered within this step). ``history``: the episode's
      earlier decisions (oldest first), where an entry before this step is found; without
      them, a lane the ego occupied at ``before`` counts as one it already occupies.

    ``spec``: the road and R3's follower model (default ``SafetySpec()``, the Table II road).
    """
    from rta.spec import SafetySpec

    spec = SafetySpec() if spec is None else spec
    i = _vehicle_hit(before, after)
    if i is None:
        return True, None
    e0, e1 = before.ego, after.ego
    if e0.speed_mps < -REVERSING_MPS or e1.speed_mps < -REVERSING_MPS:
        return True, i  # the ego moving backwards is responsible for what is behind it
    o1 = after.others[i]
    o0 = _counterpart(before, i, o1) or o1
    if o0.x_m + o0.length_m / 2 > e0.x_m - e0.length_m / 2:
        return _ahead_or_beside_caused(e0, e1, o0, o1, spec), i
    return _follower_caused([*history, before, after], i, spec), i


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

    ``controller`` has ``command(world) -> (accel_mps2, steering_rad)``; optional ``reset()``
    is called first; optional ``decide(world)`` returning an object with ``command`` and
    ``used_fallback`` is preferred (to count fallback steps).
    """
    from rta.highway import make_env

    name = getattr(controller, "name", type(controller).__name__)
    rec = EpisodeRecord(controller=name, density=float(density), seed=int(seed))
    limits = ActuatorLimits()
    try:
        env = make_env(density, seed=seed, **(env_overrides or {}))
        if hasattr(controller, "reset"):
            controller.reset()
        if getattr(controller, "drives_env", False):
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
        from rta import closed_loop

        seen: list[WorldState] = []  # the decisions so far (R3 reads where the ego entered a lane)
        for st in closed_loop.run(env, closed_loop.policy(controller), max_steps, limits=limits):
            k, world, new_world, cmd, dec = st.index, st.world, st.after, st.command, st.decision
            speed_at_decision.append(world.ego.speed_mps)
            if dec is not None:
                if getattr(dec, "source", None) is not None:
                    sources.append(str(dec.source))
                    reasons.append(str(getattr(dec, "reason", "")))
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
                rec.ego_caused, other = _ego_caused(world, new_world, spec=spec, history=seen)
                rec.extra["collided_with"] = other
            seen.append(world)
            rec.steps = k + 1
        rec.avg_speed_mps = float(np.mean(speeds)) if speeds else float("nan")
        rec.speed_first20_mps = float(np.mean(speeds[:40])) if speeds else float("nan")
        if sources:
            rec.extra.update(speed_accounting(sources, reasons, speed_at_decision, speeds))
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
        if hasattr(controller, "summary"):
            summ = controller.summary()
            rec.bc_active_ratio = summ["bc_active_ratio"]
            rec.switches = summ["switches"]
        env.close()
    except Exception as exc:  # recorded, never dropped
        rec.error = f"{type(exc).__name__}: {exc}\n{traceback.format_exc(limit=5)}"
    return rec


def reason_class(reason: str) -> str:
    """A decision's reason without its figures: the failed check and the kind of violation
    (``"R(s, AC, 1Δt) leaves phi_safe: clearance"``), for counting."""
    text = reason.split("): ", 1)[1] if reason.startswith("BC (") and "): " in reason else reason
    text = text.split("; ")[0]
    head, _, rest = text.partition(": ")
    if head == "progress rule":
        return head
    words = rest.split()
    return f"{head}: {words[0]}" if words and words[0].isalpha() else head


def speed_accounting(sources: list[str], reasons: list[str], speed_at_decision: list[float],
                     speed_after: list[float], lookahead: int = 4) -> dict[str, Any]:
    """Where the speed goes in one episode of the monitor: steps and mean speed (over the
    period each decision started) per source, the reasons of the switches away from the AC by
    count, and the speed lost in the ``lookahead`` periods (2 s) after each such switch."""
    by: dict[str, dict[str, float]] = {}
    for src, v in zip(sources, speed_at_decision, strict=False):
        e = by.setdefault(src, {"steps": 0, "speed_sum": 0.0})
        e["steps"] += 1
        e["speed_sum"] += v
    by_source = {k: {"steps": int(e["steps"]), "mean_speed_mps": e["speed_sum"] / e["steps"]} for k, e in by.items()}
    counts: dict[str, int] = {}
    lost: list[float] = []
    ac = ("ac", "ac-filtered")
    for i in range(1, len(sources)):
        if sources[i - 1] in ac and sources[i] not in ac:
            c = reason_class(reasons[i])
            counts[c] = counts.get(c, 0) + 1
            j = i + lookahead - 1  # speed_after[j]: the speed lookahead periods after decision i
            if j < len(speed_after):
                lost.append(speed_at_decision[i] - speed_after[j])
    return {"by_source": by_source, "switch_reasons": dict(sorted(counts.items(), key=lambda kv: -kv[1])),
            "speed_lost_after_switch_mps": float(np.mean(lost)) if lost else None, "switches_away_from_ac": len(lost)}


def aggregate(records: list[EpisodeRecord]) -> dict[str, Any]:
    """Table I's metrics over episodes (failed episodes count as failures in the rates)."""
    n = len(records)
    if n == 0:
        return {"episodes": 0}
    ok = [r for r in records if r.error is None]

    def mean(attr: str) -> float | None:
        vals = [getattr(r, attr) for r in ok if getattr(r, attr) is not None and math.isfinite(getattr(r, attr))]
        return float(np.mean(vals)) if vals else None

    all_ms = [x for r in ok for x in r.extra.get("decision_ms_all", [])]
    out: dict[str, Any] = {
        "episodes": n,
        "failed_episodes": n - len(ok),
        "target_lane_rate": sum(r.reached_target_lane for r in ok) / n,
        "collision_rate": sum(r.collided for r in ok) / n,
        "ego_caused_collision_rate": sum(r.collided and r.ego_caused for r in ok) / n,
        "avg_speed_mps": mean("avg_speed_mps"),
        "speed_first20_mps": mean("speed_first20_mps"),
        "traffic_speed_mps": mean("traffic_speed_mps"),
        "min_distance_m": mean("min_distance_m"),
        "avg_min_distance_m": mean("avg_min_distance_m"),
        "min_gap_m": mean("min_gap_m"),
        "avg_min_gap_m": mean("avg_min_gap_m"),
        "decision_ms_median": float(np.median(all_ms)) if all_ms else None,
        "decision_ms_p99": float(np.percentile(all_ms, 99)) if all_ms else None,
        "env_step_ms_median": mean("env_step_ms_median"),
        "fallback_step_share": (sum(r.fallback_steps for r in ok) / max(sum(r.steps for r in ok), 1)),
        "assumption_violations": (None if any(r.assumption_violations is None for r in ok)
                                  else int(sum(r.assumption_violations or 0 for r in ok))),
        "outside_guarantee_rate": (None if any(r.outside_guarantee is None for r in ok)
                                   else sum(bool(r.outside_guarantee) for r in ok) / n),
        "initial_state_outside": int(sum(not r.initial_state_ok for r in ok)),
    }
    srcs: dict[str, list[float]] = {}
    steps_total = 0
    for r in ok:
        for k, e in (r.extra.get("by_source") or {}).items():
            srcs.setdefault(k, []).append(e["steps"])
            srcs.setdefault(k + "|speed", []).append(e["mean_speed_mps"] * e["steps"])
        steps_total += sum(e["steps"] for e in (r.extra.get("by_source") or {}).values())
    if steps_total:
        out["time_share_by_source"] = {k: sum(v) / steps_total for k, v in srcs.items() if "|" not in k}
        out["speed_by_source_mps"] = {k: sum(srcs[k + "|speed"]) / sum(v) for k, v in srcs.items() if "|" not in k}
        reasons: dict[str, int] = {}
        for r in ok:
            for k, c in (r.extra.get("switch_reasons") or {}).items():
                reasons[k] = reasons.get(k, 0) + int(c)
        out["switch_reasons"] = dict(sorted(reasons.items(), key=lambda kv: -kv[1])[:8])
        lost = [
            r.extra["speed_lost_after_switch_mps"] for r in ok if r.extra.get("speed_lost_after_switch_mps") is not None
        ]
        out["speed_lost_after_switch_mps"] = float(np.mean(lost)) if lost else None
    sw = [r.switches for r in ok if r.switches is not None]
    bc = [r.bc_active_ratio for r in ok if r.bc_active_ratio is not None]
    if sw:
        out["switches_per_episode"] = float(np.mean(sw))
    if bc:
        out["bc_active_ratio"] = float(np.mean(bc))
    return out


class SimplexController:
    """The monitor as a controller (for ``run_episode``): counts modes and switches."""

    def __init__(
        self, advanced: Any, horizon_periods: int = 4, intervention: str = "switch", bc_filter: bool = False
    ) -> None:
        from rta.controllers import OrcaDrive
        from rta.monitor import RuntimeMonitor

        self.name = (
            f"simplex/{getattr(advanced, 'name', 'ac')}"
            + ("" if intervention == "switch" else f"+{intervention}")
            + ("+bcfilter" if bc_filter else "")
        )
        self.monitor = RuntimeMonitor(advanced, OrcaDrive(), horizon_periods=horizon_periods, intervention=intervention,
                                      bc_filter=bc_filter)
        self.modes: list[str] = []

    def reset(self) -> None:
        self.monitor.reset()
        self.modes = []

    def decide(self, world: WorldState) -> Any:
        d = self.monitor.decide(world)
        self.modes.append(d.mode.value)
        d.used_fallback = False  # type: ignore[attr-defined]
        return d

    def summary(self) -> dict[str, Any]:
        n = len(self.modes)
        sw = sum(1 for a, b in zip(self.modes[:-1], self.modes[1:], strict=True) if a != b)
        return {"bc_active_ratio": (self.modes.count("BC") / n) if n else None, "switches": sw}


def make_controller(name: str, horizon_periods: int = 4, intervention: str | None = None) -> Any:
    """A controller by name (:func:`rta.registry.make`): a built-in, ``simplex/<ac>[+filter]``
    (the monitor with that AC, horizon k) or ``module:attr``."""
    from rta.registry import make

    return make(name, horizon_periods, intervention)


_OPTIONAL = ("collision_step", "target_lane_step", "bc_active_ratio", "switches", "error")


def record_from_dict(d: dict[str, Any]) -> EpisodeRecord:
    """Inverse of :meth:`EpisodeRecord.to_dict` (``None`` figures back to NaN)."""
    kw: dict[str, Any] = {k: (v if v is not None or k in _OPTIONAL else float("nan")) for k, v in d.items()}
    return EpisodeRecord(**kw)


def _run_one(args: tuple[str, float, int, int, int, str, str | None]) -> dict[str, Any]:
    from rta.campaign import scenario_overrides

    name, density, seed, max_steps, horizon, scenario, intervention = args
    return run_episode(make_controller(name, horizon, intervention), density, seed, max_steps=max_steps,
                       env_overrides=scenario_overrides(scenario, seed)).to_dict()


def evaluate(name: str, density: float, episodes: int, seed: int = 0, *, workers: int = 1, max_steps: int = 200,
             progress: bool = True, horizon_periods: int = 4, scenario: str = "table2",
             intervention: str | None = None) -> dict[str, Any]:
    """``episodes`` seeded episodes (seeds ``seed, seed+1, ...``) of controller ``name`` on the
    ``scenario`` (``"table2"`` or ``"blocked-lane"``); ``intervention`` (``"switch"`` or
    ``"filter"``) for a ``simplex/...`` controller."""
    from tqdm import tqdm

    from rta.campaign import scenario_overrides
    from rta.parallel import run_jobs

    scenario_overrides(scenario, 0)  # a typed error for an unknown scenario, before any work
    if intervention is not None and not name.startswith("simplex/"):
        raise InvalidInputError(f"evaluate: intervention applies to simplex/<ac> controllers, got {name!r}")
    make_controller(name, horizon_periods, intervention)  # a typed error for a bad name, before any work
    jobs = [
        (name, float(density), seed + i, max_steps, horizon_periods, scenario, intervention) for i in range(episodes)
    ]
    by_index: dict[int, dict[str, Any]] = {}
    with tqdm(total=len(jobs), desc=f"{name} density {density}", disable=not progress, unit="ep") as bar:
        for i, r in run_jobs(_run_one, jobs, workers=workers):
            by_index[i] = r
            bar.update(1)
    results = [by_index[i] for i in range(len(jobs))]
    recs = [record_from_dict(r) for r in results]
    per_episode = []
    for r in results:
        r = dict(r)
        r["extra"] = {k: v for k, v in r.get("extra", {}).items() if k != "decision_ms_all"}
        per_episode.append(r)
    return {"controller": name, "density": float(density), "seed": seed, "horizon_periods": horizon_periods,
            "scenario": scenario, "intervention": intervention,
            "metrics": aggregate(recs), "per_episode": per_episode}
