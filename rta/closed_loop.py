"""One closed loop over highway-env: read the world, decide, apply, step.

Every episode loop of the project runs through :func:`run` — the evaluation
(:func:`rta.evaluation.run_episode`), every trace (:func:`rta.trace.run_trace`: the property
traces and the proof obligations' counterexamples, in one format), PO2's timing, the GIF
renderer, the snapshot and the decision-time benchmark — so the order of reading, deciding,
applying and stopping is written once::

    for step in closed_loop.run(env, closed_loop.policy(controller), 200):
        ...  # step.world, step.command, step.decision, step.after, step.decision_ms, ...

The loop reads the true world from the environment (:func:`rta.highway.adapter.world_from_env`),
hands the policy what it measures (``measure``, e.g. a disturbance's measurement error), applies
the command through the actuator box (:meth:`ActuatorLimits.to_action`), and ends after the step
in which the ego crashed or the environment terminated, or when the policy returns ``None``
(the caller has recorded why).
"""

from __future__ import annotations

import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from typing import Any

from rta.controllers.base import ActuatorLimits
from rta.highway.adapter import world_from_env
from rta.world import WorldState

__all__ = ["Step", "policy", "run"]

#: ``(index, measured world) -> (command, decision)``; ``None`` stops the loop before the step
Policy = Callable[[int, WorldState], "tuple[tuple[float, float], Any] | None"]


@dataclass(frozen=True)
class Step:
    """One period of the loop.

    Attributes:
        index: the decision's number, from 0.
        world: the true world when the decision was taken.
        measured: what the policy was given (``world`` unless a measurement was installed).
        command: the command applied, ``(accel_mps2, steering_rad)`` before the actuator box.
        decision: what the policy returned beside the command (a monitor's
            :class:`rta.monitor.Decision`, or ``None`` for a plain controller).
        after: the true world after the environment's step.
        decision_ms, env_ms: wall time of the policy and of the environment's step.
        terminated: the environment ended the episode (terminated or truncated).
    """

    index: int
    world: WorldState
    measured: WorldState
    command: tuple[float, float]
    decision: Any
    after: WorldState
    decision_ms: float
    env_ms: float
    terminated: bool

    @property
    def collided(self) -> bool:
        """The ego crashed in this step."""
        return bool(self.after.ego.crashed)

    @property
    def done(self) -> bool:
        """The loop ends after this step."""
        return self.collided or self.terminated


def policy(controller: Any) -> Policy:
    """The policy of a controller: its ``decide(world)`` (whose result has a ``command``) when it
    has one, else its ``command(world)``."""
    if hasattr(controller, "decide"):
        def _decide(_k: int, world: WorldState) -> tuple[tuple[float, float], Any]:
            d = controller.decide(world)
            return d.command, d
        return _decide

    def _command(_k: int, world: WorldState) -> tuple[tuple[float, float], Any]:
        return controller.command(world), None
    return _command


def run(env: Any, decide: Policy, steps: int, *, measure: Callable[[WorldState, int], WorldState] | None = None,
        before_step: Callable[[int, WorldState, tuple[float, float], Any], None] | None = None,
        limits: ActuatorLimits | None = None) -> Iterator[Step]:
    """Run ``decide`` for at most ``steps`` periods of ``env`` and yield every :class:`Step`.

    Args:
        env: a highway-env environment, reset.
        decide: ``(index, measured world) -> (command, decision)`` (see :func:`policy`), or
            ``None`` to stop before stepping.
        steps: the most periods to run.
        measure: ``(true world, index) -> measured world`` (default: the true world).
        before_step: called with ``(index, world, command, decision)`` before the environment
            steps (e.g. to render the frame the decision was taken on).
        limits: the actuator box the command is applied through (default ``ActuatorLimits()``).
    """
    lim = limits or ActuatorLimits()
    world = world_from_env(env)
    for k in range(steps):
        measured = measure(world, k) if measure is not None else world
        t0 = time.perf_counter()
        out = decide(k, measured)
        decision_ms = 1e3 * (time.perf_counter() - t0)
        if out is None:
            return
        command, decision = out
        if before_step is not None:
            before_step(k, world, command, decision)
        t1 = time.perf_counter()
        _, _, terminated, truncated, _ = env.step(lim.to_action(*command))
        env_ms = 1e3 * (time.perf_counter() - t1)
        after = world_from_env(env)
        step = Step(k, world, measured, command, decision, after, decision_ms, env_ms, bool(terminated or truncated))
        yield step
        if step.done:
            return
        world = after
