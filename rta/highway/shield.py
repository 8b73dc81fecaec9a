"""The Simplex shield: a gymnasium wrapper that puts the runtime monitor between an agent and
a highway-env environment with ContinuousAction."""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np

from reach import BicycleParams
from reach.errors import InvalidInputError, UnknownOptionError
from rta.controllers.base import ActuatorLimits
from rta.highway.adapter import check_continuous_action, road_from_env, world_from_env
from rta.highway.meta_action import META_ACTIONS, MetaActionController
from rta.monitor import BrakeInLane, Decision, Proposal, RuntimeMonitor
from rta.spec import Assumptions, SafetySpec

__all__ = ["SimplexShield", "ExternalProposal"]

#: the other vehicles' class that the declared model (docs/assumptions.md) is of
_IDM_PATH = "highway_env.vehicle.behavior.IDMVehicle"
#: IDMVehicle's class parameters (with those it inherits) as docs/assumptions.md measured them:
#: highway-env's defaults. ``DELTA`` is drawn per vehicle in ``DELTA_RANGE`` by
#: ``randomize_behavior`` (highway-v0 and the Table II scenario call it)
_IDM_DEFAULTS: dict[str, Any] = {
    "ACC_MAX": 6.0, "COMFORT_ACC_MAX": 3.0, "COMFORT_ACC_MIN": -5.0, "DISTANCE_WANTED": 10.0, "TIME_WANTED": 1.5,
    "DELTA": 4.0, "DELTA_RANGE": (3.5, 4.5), "POLITENESS": 0.0, "LANE_CHANGE_MIN_ACC_GAIN": 0.2,
    "LANE_CHANGE_MAX_BRAKING_IMPOSED": 2.0, "LANE_CHANGE_DELAY": 1.0, "TAU_ACC": 0.6, "TAU_HEADING": 0.2,
    "TAU_LATERAL": 0.6, "TAU_PURSUIT": 0.1, "KP_A": 1 / 0.6, "KP_HEADING": 1 / 0.2, "KP_LATERAL": 1 / 0.6,
    "MAX_STEERING_ANGLE": np.pi / 3, "DELTA_SPEED": 5.0, "LENGTH": 5.0, "WIDTH": 2.0, "MAX_SPEED": 40.0,
    "MIN_SPEED": -40.0,
}


def _same(a: Any, b: Any) -> bool:
    try:
        x, y = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
        return x.shape == y.shape and bool(np.allclose(x, y, rtol=0.0, atol=1e-12))
    except (TypeError, ValueError):
        return False


def _plant_frequencies(cfg: dict[str, Any]) -> tuple[float, int]:
    """The policy period and the simulation sub-steps per action, as highway-env's
    ``AbstractEnv._simulate`` runs them (``int(simulation_frequency // policy_frequency)`` steps
    of ``1 / simulation_frequency``, while ``env.time`` advances ``1 / policy_frequency``); a
    ratio that is not an integer is refused (the action would be held for less than the period)."""
    where = "SimplexShield"
    got = {}
    for key in ("policy_frequency", "simulation_frequency"):
        v = cfg.get(key)
        if isinstance(v, bool) or not isinstance(v, (int, float, np.integer, np.floating)) or not 0 < v < np.inf:
            raise InvalidInputError(f"{where}: expected the environment's {key} a finite number > 0 (Hz), got {v!r}")
        got[key] = float(v)
    pol, sim = got["policy_frequency"], got["simulation_frequency"]
    ratio = sim / pol
    n = int(sim // pol)
    if n < 1 or abs(ratio - round(ratio)) > 1e-9 or n != round(ratio):
        raise InvalidInputError(
            f"{where}: expected simulation_frequency / policy_frequency an integer >= 1 (highway-env holds each "
            f"action for int(simulation_frequency // policy_frequency) sub-steps of 1 / simulation_frequency while "
            f"the policy period is 1 / policy_frequency), got {sim:g} Hz / {pol:g} Hz = {ratio:g}"
        )
    return 1.0 / pol, n


def _check_other_vehicles(base: Any) -> None:
    """The other vehicles are the declared model's: the configured ``other_vehicles_type`` is
    highway-env's IDMVehicle with its default class parameters, and every other vehicle on the
    road is one (its ``DELTA`` in ``DELTA_RANGE``, its size the class's) or a crashed ``Vehicle``
    (the blocked-lane scenario's). Anything else is refused with what was expected and what came."""
    from highway_env import utils
    from highway_env.vehicle.behavior import IDMVehicle
    from highway_env.vehicle.kinematics import Vehicle

    where = "SimplexShield"
    path = base.config.get("other_vehicles_type")
    cls: Any = path
    if isinstance(path, str):
        try:
            cls = utils.class_from_path(path)
        except (ImportError, AttributeError, ValueError):
            cls = None
    if cls is not IDMVehicle:
        raise UnknownOptionError(
            f"{where}: expected other_vehicles_type {_IDM_PATH!r} (the model of docs/assumptions.md), got {path!r}"
        )
    for name, want in _IDM_DEFAULTS.items():
        have = getattr(IDMVehicle, name, None)
        if not _same(have, want):
            raise InvalidInputError(
                f"{where}: expected IDMVehicle.{name} = {want!r} (highway-env's default, the model of "
                f"docs/assumptions.md), got {have!r}"
            )
    lo, hi = _IDM_DEFAULTS["DELTA_RANGE"]
    for k, v in enumerate(u for u in base.road.vehicles if u is not base.vehicle):
        if type(v) is Vehicle and bool(getattr(v, "crashed", False)):
            continue
        if type(v) is not IDMVehicle:
            raise UnknownOptionError(
                f"{where}: expected every other vehicle an IDMVehicle (or a crashed Vehicle), got other vehicle {k}: "
                f"{type(v).__module__}.{type(v).__name__}"
            )
        for name, want in _IDM_DEFAULTS.items():
            have = getattr(v, name, None)
            ok = (lo - 1e-12 <= float(have) <= hi + 1e-12) if name == "DELTA" else _same(have, want)
            if not ok:
                raise InvalidInputError(
                    f"{where}: expected other vehicle {k}'s {name} "
                    + (f"in DELTA_RANGE [{lo}, {hi}]" if name == "DELTA" else f"= {want!r} (IDMVehicle's default)")
                    + f", got {have!r}"
                )


def _check_orca_drive(baseline: Any, period_s: float, substeps: int, lanes: int, lane_width_m: float,
                      length_m: float, width_m: float, limits: ActuatorLimits) -> None:
    """An ORCA-Drive baseline plans with the plant it is given: its period, sub-steps, road, the
    ego's size and an actuator box inside the environment's; a mismatch is refused, naming the
    overrides to build it with (its config is the user's, not rewritten)."""
    from rta.controllers.orca_drive import OrcaDriveConfig

    c = getattr(baseline, "config", None)
    if not isinstance(c, OrcaDriveConfig):
        return
    want = {"period_s": period_s, "substeps": substeps, "lanes": lanes, "lane_width_m": lane_width_m,
            "length_m": length_m, "width_m": width_m}
    bad = {k: v for k, v in want.items() if not _same(getattr(c, k), v)}
    if bad:
        got = ", ".join(f"{k}={getattr(c, k)!r}" for k in bad)
        fix = ", ".join(f"{k}={v!r}" for k, v in bad.items())
        raise InvalidInputError(
            f"SimplexShield: expected ORCA-Drive configured for the environment's plant ({fix}), got {got}: build it "
            f"with OrcaDrive({fix})"
        )
    a = c.actuators
    if (a.accel_min_mps2 < limits.accel_min_mps2 - 1e-12 or a.accel_max_mps2 > limits.accel_max_mps2 + 1e-12
            or a.steering_max_rad > limits.steering_max_rad + 1e-12):
        raise InvalidInputError(
            f"SimplexShield: expected ORCA-Drive's actuator box inside the environment's (accel "
            f"[{limits.accel_min_mps2}, {limits.accel_max_mps2}] m/s², steering ±{limits.steering_max_rad:.4f} rad), "
            f"got accel [{a.accel_min_mps2}, {a.accel_max_mps2}] m/s², steering ±{a.steering_max_rad:.4f} rad"
        )


class ExternalProposal:
    """The AC seen by the monitor when an agent proposes through the shield: a black box whose
    ``command_set`` is the actuator box (or the ``inner`` controller's, which also answers
    ``command`` for ``step(None)``). The proposal itself reaches the monitor as a
    :class:`~rta.monitor.Proposal` argument of ``decide``."""

    name = "external"

    def __init__(self, limits: ActuatorLimits, inner: Any | None = None) -> None:
        self.limits = limits
        self.inner = inner

    @property
    def command_set_ignores_world(self) -> bool:
        return self.inner is None or bool(getattr(self.inner, "command_set_ignores_world", False))

    def command(self, world: Any) -> tuple[float, float]:
        if self.inner is None:
            raise InvalidInputError("SimplexShield.step: expected a proposed action (no advanced controller given)")
        return self.inner.command(world)

    def command_set(self, world_set: Any) -> Any:
        if self.inner is not None:
            return self.inner.command_set(world_set)
        return self.limits.box()  # an external agent is a black box

    def proposal(self, action: Any) -> Proposal:
        """The agent's normalised action as a proposal: its command, or a fault naming what came."""
        try:
            a = np.asarray(action, dtype=float).reshape(-1)
        except (TypeError, ValueError):
            return Proposal(None, f"agent action {action!r}: expected 2 numbers in [-1, 1]")
        if a.shape != (2,):
            return Proposal(None, f"agent action {a.tolist()!r}: expected 2 numbers in [-1, 1], got {a.size}")
        if not np.all(np.isfinite(a)):
            return Proposal(None, f"agent action {a.tolist()!r}: non-finite, expected 2 finite numbers in [-1, 1]")
        if np.any(np.abs(a) > 1.0 + 1e-9):
            return Proposal(None, f"agent action {a.tolist()!r}: outside the action space [-1, 1]^2")
        return Proposal(self.limits.from_action(a))


class SimplexShield(gym.Wrapper):
    """``shield.step(proposed_action)`` (an action normalised to ``[-1, 1]²``, as highway-env's
    ContinuousAction takes it; default ``horizon_periods=1``, Table I's): the monitor decides
    whether the proposal (or, with
    ``advanced`` and ``proposed_action=None``, the advanced controller's command) is applied,
    or the baseline drives. ``info["rta"]`` holds the mode, the applied action, the reason and
    the decision time.

    ``action="meta"``: the agent speaks highway-env's meta-actions (``DiscreteMetaAction``'s
    numbering): ``action_space`` is ``Discrete(5)`` and ``step(i)`` proposes the continuous
    command highway-env's ``MDPVehicle`` would apply for meta-action ``i`` at this state
    (:class:`rta.highway.meta_action.MetaActionController`, on the grid ``target_speeds``;
    default ``MDPVehicle.DEFAULT_TARGET_SPEEDS``), clipped into the actuator box; the monitor
    certifies it like any agent's proposal. A bad meta-action is a fault naming what came. The
    target lane and target speed are the agent's: kept across steps whoever drove, restarted
    from the ego's lane and speed on ``reset``; ``info["rta"]["meta_action"]`` shows them."""

    def __init__(self, env: gym.Env, baseline: Any, advanced: Any | None = None, spec: SafetySpec | None = None,
                 assumptions: Assumptions | None = None, horizon_periods: int = 1, *, intervention: str = "switch",
                 progress_periods: int | None = 4, action: str = "continuous", target_speeds: Any = None) -> None:
        super().__init__(env)
        if action not in ("continuous", "meta"):
            raise UnknownOptionError(f"SimplexShield: expected action 'continuous' or 'meta', got {action!r}")
        # the plant read from the environment: what is modelled is passed on, the rest refused
        # (docs/monitor.md, "The shield")
        check_continuous_action(env)
        from highway_env.vehicle.kinematics import Vehicle

        base = env.unwrapped
        cfg = base.config  # type: ignore[attr-defined]
        if cfg.get("manual_control", False):
            raise InvalidInputError("SimplexShield: expected manual_control False (the shield's action is applied), "
                                    "got True")
        #: Δt and highway-env's sub-steps per action (``_simulate``)
        self.period_s, self.substeps = _plant_frequencies(cfg)
        at = base.action_type  # type: ignore[attr-defined]
        ego = base.vehicle  # type: ignore[attr-defined]
        if type(ego) is not Vehicle:
            raise UnknownOptionError(
                "SimplexShield: expected the ego a highway_env.vehicle.kinematics.Vehicle (the kinematic bicycle; "
                f"ContinuousAction with dynamical False), got {type(ego).__module__}.{type(ego).__name__}"
            )
        self.limits = ActuatorLimits(
            float(at.acceleration_range[0]), float(at.acceleration_range[1]), float(at.steering_range[1])
        )
        if not (self.limits.accel_min_mps2 < 0.0 < self.limits.accel_max_mps2 and _same(-at.steering_range[0],
                                                                                        at.steering_range[1])):
            raise InvalidInputError(
                "SimplexShield: expected acceleration_range (a_min < 0 < a_max) and a symmetric steering_range, got "
                f"{list(at.acceleration_range)!r} and {list(at.steering_range)!r}"
            )
        road = road_from_env(base, where="SimplexShield")
        lanes, lane_width = road.lanes, road.lane_width_m
        _check_other_vehicles(base)
        # the ego's model as this environment configures it (speed clamp, actuator box, size)
        speed = at.speed_range if at.speed_range else (at.controlled_vehicle.MIN_SPEED, at.controlled_vehicle.MAX_SPEED)
        params = BicycleParams.highway_env(
            speed_range=(float(speed[0]), float(speed[1])),
            accel_min_mps2=self.limits.accel_min_mps2,
            accel_max_mps2=self.limits.accel_max_mps2,
            steering_max_rad=self.limits.steering_max_rad,
            length_m=float(ego.LENGTH),
            width_m=float(ego.WIDTH),
        )
        _check_orca_drive(baseline, self.period_s, self.substeps, lanes, lane_width, float(ego.LENGTH),
                          float(ego.WIDTH), self.limits)
        self.proposal = ExternalProposal(self.limits, advanced)
        #: the meta-action agent's conversion (``action="meta"``), else ``None``
        self.meta: MetaActionController | None = None
        if action == "meta":
            self.meta = MetaActionController(self.limits, target_speeds)
            self.action_space = gym.spaces.Discrete(len(META_ACTIONS))
        elif target_speeds is not None:
            raise InvalidInputError("SimplexShield: expected target_speeds only with action='meta', got "
                                    f"{target_speeds!r} with action='continuous'")
        brake = min(5.0, -self.limits.accel_min_mps2)
        if spec is None:
            # one policy period of reaction; the ego's guaranteed braking within the actuator box
            spec = SafetySpec(lanes=lanes, lane_width_m=lane_width, reaction_s=self.period_s, ego_brake_mps2=brake)
        elif spec.lanes != lanes or not _same(spec.lane_width_m, lane_width):
            raise InvalidInputError(
                f"SimplexShield: expected a spec of the environment's road ({lanes} lanes of {lane_width} m), got "
                f"{spec.lanes} lanes of {spec.lane_width_m} m"
            )
        backup = BrakeInLane(brake_mps2=brake, period_s=self.period_s, limits=self.limits)
        self.monitor = RuntimeMonitor(self.proposal, baseline, spec, assumptions, horizon_periods, params=params,
                                      intervention=intervention, progress_periods=progress_periods, backup=backup,
                                      substeps=self.substeps, period_s=self.period_s)
        self.last_decision: Decision | None = None
        self.initial_report: dict[str, Any] | None = None
        self._initial_pending = True

    def reset(self, **kwargs: Any) -> tuple[Any, dict]:
        obs, info = self.env.reset(**kwargs)
        self.monitor.reset()
        if self.meta is not None:
            self.meta.reset()
        info = dict(info)
        info["rta_initial"] = self._initial_report()
        return obs, info

    def _initial_report(self) -> dict[str, Any]:
        """Theorem 1's condition (1) for the current start, and the premises it violates:
        reported (in ``info["rta_initial"]`` of ``reset``, or of the first ``step`` for an
        environment that was never reset through the shield, e.g. ``env_from_world``), not raised."""
        self._initial_pending = False
        verdict, issues = self.monitor.check_initial(world_from_env(self.env))
        self.initial_report = {"initial_state_ok": verdict.ok, "reason": verdict.describe(),
                               "assumption_violations": [v.to_dict() for v in issues]}
        return self.initial_report

    def step(self, proposed_action: Any = None) -> tuple[Any, Any, bool, bool, dict]:
        if proposed_action is None and self.proposal.inner is None:
            want = "a proposed action in [-1, 1]^2" if self.meta is None else "a proposed meta-action 0-4"
            raise InvalidInputError(
                f"SimplexShield.step: expected {want} (no advanced controller "
                "was given to drive on step(None))"
            )
        if self.meta is not None and proposed_action is not None:
            base: Any = self.env.unwrapped
            proposal = self.meta.proposal(base.vehicle, base.road.network, proposed_action)
        else:
            proposal = None if proposed_action is None else self.proposal.proposal(proposed_action)
        initial = self._initial_report() if self._initial_pending else None
        world = world_from_env(self.env)
        dec = self.monitor.decide(world, proposal)
        self.last_decision = dec
        action = self.limits.to_action(*dec.command)
        obs, reward, terminated, truncated, info = self.env.step(action)
        info = dict(info)
        # the premises checked on the world this step ended in (the next decision reads the same
        # check): a step that ends the episode in a collision still reports what led to it
        after = world_from_env(self.env)
        seen = self.monitor.observe(after)
        guarantee = "void" if dec.guarantee == "void" else ("outside" if seen else "holds")
        info["rta"] = {"mode": dec.mode.value, "applied_action": action.tolist(), "command": list(dec.command),
                       "source": dec.source, "reason": dec.reason, "decision_ms": dec.decision_ms,
                       "assumption_violations": [v.to_dict() for v in seen], "guarantee": guarantee}
        hit = _collision(world, after)
        if hit is not None:
            # a collision of the ego: by the premise check's own record, whether a premise report
            # named the vehicle hit at or before this step (else the guarantee failed silently)
            rep = self.monitor.reported(after.others[hit].vehicle_id)
            info["rta"]["collision"] = {"vehicle": hit, "vehicle_id": after.others[hit].vehicle_id,
                                        "premise_reported": rep}
            if not rep:
                info["rta"]["guarantee"] = "failed"
        if self.meta is not None:
            info["rta"]["meta_action"] = self.meta.state()
        if initial is not None:
            info["rta_initial"] = initial
        return obs, reward, terminated, truncated, info


def _collision(before: Any, after: Any) -> int | None:
    """The index of the other vehicle the ego collided with during the step — the one the
    responsibility rule judges (``rta.eval.responsibility.vehicle_hit``: the crashed vehicle touching
    the ego, a newly crashed one first) — or ``None`` when the ego was not newly crashed."""
    from rta.eval.responsibility import vehicle_hit

    if not after.ego.crashed or before.ego.crashed or not after.others:
        return None
    hit = vehicle_hit(before, after)
    if hit is None:  # no other vehicle flagged crashed: the nearest footprint, never nothing
        gaps = [after.ego.gap_m(o) for o in after.others]
        hit = min(range(len(gaps)), key=gaps.__getitem__)
    return int(hit)

