"""The Simplex shield: a gymnasium wrapper that puts the runtime monitor between an agent and
a highway-env environment with ContinuousAction."""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np

from reach import BicycleParams
from reach.errors import InvalidInputError
from rta.controllers.base import ActuatorLimits
from rta.highway.adapter import check_continuous_action, world_from_env
from rta.monitor import Decision, Proposal, RuntimeMonitor
from rta.spec import Assumptions, SafetySpec

__all__ = ["SimplexShield", "ExternalProposal"]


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
    the decision time."""

    def __init__(self, env: gym.Env, baseline: Any, advanced: Any | None = None, spec: SafetySpec | None = None,
                 assumptions: Assumptions | None = None, horizon_periods: int = 1, *, intervention: str = "switch",
                 progress_periods: int | None = 4) -> None:
        super().__init__(env)
        check_continuous_action(env)
        at = env.unwrapped.action_type  # type: ignore[attr-defined]
        self.limits = ActuatorLimits(
            float(at.acceleration_range[0]), float(at.acceleration_range[1]), float(at.steering_range[1])
        )
        # the ego's model as this environment configures it (speed clamp, actuator box)
        speed = at.speed_range if at.speed_range else (at.controlled_vehicle.MIN_SPEED, at.controlled_vehicle.MAX_SPEED)
        params = BicycleParams.highway_env(
            speed_range=(float(speed[0]), float(speed[1])),
            accel_min_mps2=self.limits.accel_min_mps2,
            accel_max_mps2=self.limits.accel_max_mps2,
            steering_max_rad=self.limits.steering_max_rad,
        )
        self.proposal = ExternalProposal(self.limits, advanced)
        if spec is None:
            spec = SafetySpec(lanes=int(env.unwrapped.config.get("lanes_count", 3)))  # type: ignore[attr-defined]
        self.monitor = RuntimeMonitor(self.proposal, baseline, spec, assumptions, horizon_periods, params=params,
                                      intervention=intervention, progress_periods=progress_periods)
        self.last_decision: Decision | None = None
        self.initial_report: dict[str, Any] | None = None
        self._initial_pending = True

    def reset(self, **kwargs: Any) -> tuple[Any, dict]:
        obs, info = self.env.reset(**kwargs)
        self.monitor.reset()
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
            raise InvalidInputError(
                "SimplexShield.step: expected a proposed action in [-1, 1]^2 (no advanced controller "
                "was given to drive on step(None))"
            )
        proposal = None if proposed_action is None else self.proposal.proposal(proposed_action)
        initial = self._initial_report() if self._initial_pending else None
        world = world_from_env(self.env)
        dec = self.monitor.decide(world, proposal)
        self.last_decision = dec
        action = self.limits.to_action(*dec.command)
        obs, reward, terminated, truncated, info = self.env.step(action)
        info = dict(info)
        info["rta"] = {"mode": dec.mode.value, "applied_action": action.tolist(), "command": list(dec.command),
                       "source": dec.source, "reason": dec.reason, "decision_ms": dec.decision_ms,
                       "assumption_violations": [v.to_dict() for v in dec.assumption_violations]}
        if initial is not None:
            info["rta_initial"] = initial
        return obs, reward, terminated, truncated, info
