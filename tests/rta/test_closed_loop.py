"""The one closed loop (``rta.closed_loop.run``): what the policy reads, when the loop stops."""

from __future__ import annotations

import dataclasses

from rta import closed_loop
from rta.world import VehicleState, WorldState


def _env(gap_m: float = 60.0, speed_mps: float = 15.0):
    from rta.highway import env_from_world

    block = (VehicleState(gap_m, 4.0, 0.0, 0.0, crashed=True),)
    return env_from_world(WorldState(VehicleState(0.0, 4.0, 0.0, speed_mps), block))


def test_a_policy_returning_none_stops_the_loop_before_the_step() -> None:
    env = _env()
    seen: list[float] = []

    def decide(k: int, w: WorldState):
        seen.append(w.time_s)
        return ((0.0, 0.0), None) if k < 2 else None

    steps = list(closed_loop.run(env, decide, 10))
    assert [s.index for s in steps] == [0, 1] and len(seen) == 3
    assert steps[1].after.time_s > steps[0].after.time_s > steps[0].world.time_s
    assert steps[1].world == steps[0].after  # the next decision reads the state the step left
    env.close()


def test_the_loop_ends_after_the_step_in_which_the_ego_crashed() -> None:
    env = _env(gap_m=25.0)
    steps = list(closed_loop.run(env, lambda k, w: ((5.0, 0.0), None), 20))
    assert steps[-1].collided and steps[-1].done
    assert not any(s.collided for s in steps[:-1]) and len(steps) < 20
    env.close()


def test_the_policy_reads_the_measurement_and_the_hook_sees_the_true_world() -> None:
    env = _env()
    hooked: list[tuple[float, float]] = []

    def measure(w: WorldState, k: int) -> WorldState:
        return dataclasses.replace(w, ego=dataclasses.replace(w.ego, x_m=w.ego.x_m + 100.0))

    def decide(k: int, w: WorldState):
        return (-1.0, 0.0), w.ego.x_m

    steps = list(closed_loop.run(env, decide, 2, measure=measure,
                                 before_step=lambda k, w, c, d: hooked.append((w.ego.x_m, d))))
    for s, (x_true, x_read) in zip(steps, hooked, strict=True):
        assert s.measured.ego.x_m == s.world.ego.x_m + 100.0 == x_read == x_true + 100.0
        assert s.command == (-1.0, 0.0) and s.decision == x_read and s.decision_ms >= 0.0 and s.env_ms > 0.0
    env.close()
