"""Simulating one sample of a proof obligation's cell in highway-env, observed.

``run_observed(trace)`` runs a ``guarded`` or ``alone`` :class:`rta.trace.Trace` exactly as
:func:`rta.trace.run_trace` does — the same environment (:func:`env_from_world` on the
trace's world), the same disturbance installed on highway-env's own vehicles, the same loop
and the same checks (``rta.trace._run_controller``) — so ``simplex-drive replay`` of the trace
sees the same run; beside the verdict it records what the *other* vehicles did (their lane
and speed after every step), so that a sample can say whether the behaviour it asked for
(a lane change, a stop in a queue, braking, reaching the speed cap) really happened.

The behaviours are highway-env's own: a vehicle brakes or accelerates through
:class:`~rta.highway.disturbance.Disturbance` (its IDM acceleration replaced inside the
assumptions' bounds), stops in a queue behind standing (crashed) vehicles with IDM's own
braking, changes lanes when MOBIL decides to (a standing vehicle ahead in its lane). Nothing
here changes highway-env's dynamics; the observation wraps ``env.step`` of this one
environment instance only to read the road after each step.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from reach.errors import InvalidInputError
from rta.highway.adapter import world_from_env

__all__ = ["Observation", "run_observed"]


@dataclass
class Observation:
    """The other vehicles after every step: ``lanes[i]`` and ``speeds[i]`` per vehicle (in the
    world's order), the first entry the start."""

    lanes: list[list[int]] = field(default_factory=list)
    speeds: list[list[float]] = field(default_factory=list)

    def add(self, world: Any) -> None:
        for i, o in enumerate(world.others):
            while len(self.lanes) <= i:
                self.lanes.append([])
                self.speeds.append([])
            self.lanes[i].append(int(o.lane))
            self.speeds[i].append(float(o.speed_mps))

    def changed_lane(self, i: int = 0) -> bool:
        """Vehicle ``i``'s lane index changed (MOBIL's decision, read as highway-env's
        ``lane_index`` of the closest lane)."""
        ln = self.lanes[i] if i < len(self.lanes) else []
        return len(set(ln)) > 1

    def min_speed(self, i: int = 0) -> float:
        return min(self.speeds[i]) if i < len(self.speeds) and self.speeds[i] else float("nan")

    def max_speed(self, i: int = 0) -> float:
        return max(self.speeds[i]) if i < len(self.speeds) and self.speeds[i] else float("nan")


def run_observed(trace: Any) -> tuple[Any, Observation]:
    """``(run_trace(trace)'s TraceResult, what the other vehicles did)`` for a ``guarded`` or
    ``alone`` trace that starts from a given world."""
    from rta.spec import SafetySpec
    from rta.trace import Trace, _run_controller
    from rta.world import WorldState

    from .scenario import env_from_world

    if not isinstance(trace, Trace) or trace.world is None or trace.role not in ("guarded", "alone"):
        raise InvalidInputError(
            "run_observed: expected an rta.trace.Trace with a world and role 'guarded' or 'alone', got "
            f"{trace!r}"[:200]
        )
    spec_ = SafetySpec(lanes=trace.lanes)
    A = trace.disturbance.assumptions()
    env = env_from_world(WorldState.from_dict(trace.world), lanes_count=trace.lanes)
    obs = Observation()
    try:
        trace.disturbance.install(env, A)
        obs.add(world_from_env(env))
        step = env.step

        def observed_step(action: Any) -> Any:
            out = step(action)
            obs.add(world_from_env(env))
            return out

        env.step = observed_step  # this instance only: read the road after each step
        res = _run_controller(trace, env, spec_, A, None)
    finally:
        env.close()
    return res, obs
