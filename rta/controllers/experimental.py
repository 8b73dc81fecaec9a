"""Experimental advanced controllers, not policies to ship: greedy ACs that ask for the
actuator's full acceleration at every period and exact followers that run alone. Behind the
monitor in filter mode (which keeps the AC's steering and lowers its acceleration to the
largest one the sound check accepts), the greedy ones drive as fast as the monitor lets a car
drive along the lateral path they choose: they measure the ceiling that the monitor's checks
put on any AC's speed, for that path.

    M=simplex/rta.controllers.experimental
    simplex-drive table1 --episodes 20 --no-dummy --workers 2 --out out/table1_ceiling \\
        --rows $M:GreedyOrcaSteering+filter,$M:GreedyLaneKeeping+filter

and the summary against ORCA-Drive alone on the same seeds:

    python -m rta.controllers.experimental --baseline BASELINE/episodes.jsonl out/table1_ceiling/episodes.jsonl ...

* ``GreedyOrcaSteering``: ORCA-Drive's steering (its lane choice, overtaking included, and its
  collision avoidance), full throttle;
* ``GreedyLaneKeeping``: toward the target lane's centre (the scenario's middle lane), then in
  it, full throttle;
* ``ExactFollower``, ``ExactOrcaSteering``, ``ExactFollowerLeader5``, ``ExactFollowerLeader3``:
  run alone, the largest acceleration that keeps the clearance under exactly the leader
  premise (see each class).

The greedy ones are black boxes to the monitor: ``command_set`` is the actuator box's throttle
row. (Campaigns before this module named them ``benchmarks.ceiling_acs:<class>``.)
"""

from __future__ import annotations

import argparse
import collections
import json
import math

import numpy as np

from reach import Interval
from rta.constants import SIMULATION_FREQUENCY_HZ, SUBSTEPS_PER_PERIOD
from rta.controllers.base import ActuatorLimits
from rta.controllers.orca_drive import OrcaDrive
from rta.world import WorldSet, WorldState

__all__ = [
    "GreedyOrcaSteering",
    "GreedyLaneKeeping",
    "ExactFollower",
    "ExactOrcaSteering",
    "ExactFollowerLeader5",
    "ExactFollowerLeader3",
    "summary",
]


class _Greedy:
    name = "greedy"
    command_set_ignores_world = True

    def __init__(self) -> None:
        self.limits = ActuatorLimits()
        self.orca = OrcaDrive()

    def reset(self) -> None:
        self.orca.reset()

    def steering(self, world: WorldState) -> float:
        raise NotImplementedError

    def command(self, world: WorldState) -> tuple[float, float]:
        return (self.limits.accel_max_mps2, self.steering(world))

    def command_set(self, world_set: WorldSet) -> Interval:
        """Full throttle, any steering (sound for both)."""
        lim = self.limits
        return Interval([lim.accel_max_mps2, -lim.steering_max_rad], [lim.accel_max_mps2, lim.steering_max_rad])


class GreedyOrcaSteering(_Greedy):
    """ORCA-Drive's steering, full throttle."""

    name = "greedy-orca-steering"

    def steering(self, world: WorldState) -> float:
        return float(self.orca.decide(world).command[1])


class GreedyLaneKeeping(_Greedy):
    """Toward the target lane's centre at full throttle (ORCA-Drive's tracking law for the
    heading, lateral gain 0.5 /s, at most 2 m/s sideways)."""

    name = "greedy-lane-keeping"

    def steering(self, world: WorldState) -> float:
        c = self.orca.config
        ego = world.ego
        lane = c.target_lane if c.target_lane is not None else round(ego.y_m / c.lane_width_m)
        vy = float(np.clip(0.5 * (lane * c.lane_width_m - ego.y_m), -2.0, 2.0))
        vx = max(ego.speed_mps, 1.0)
        return float(self.orca.track(world, np.array([vx, vy]))[1])


class ExactFollower(GreedyLaneKeeping):
    """Runs *alone*, not behind the monitor: the lateral path of ``GreedyLaneKeeping`` with the
    largest acceleration that keeps the 0.5 m clearance to every vehicle ahead that overlaps the
    ego's lateral band or its target lane, under exactly the premise the monitor's leader check
    rests on — that vehicle brakes at 6 m/s² to a stop (IDM's ``ACC_MAX``) while the ego holds
    the command for one period and then brakes at 5 m/s² (the backup) — on the simulator's own
    0.1 s Euler sub-steps, in one dimension, with no sets and no other premise. Its speed is
    what in-lane driving can reach when only that premise binds: an upper bound on what tighter
    sets could give the monitor on this path (it ignores cut-ins and followers, so it may
    collide; its collisions are counted, not excused)."""

    name = "exact-follower"
    clearance_m = 0.5
    leader_brake_mps2 = 6.0
    backup_brake_mps2 = 5.0

    def _ok(self, a: float, v0: float, gap0: float, vl: float) -> bool:
        dt = 1.0 / SIMULATION_FREQUENCY_HZ  # the simulator's Euler sub-step
        x, v, t = 0.0, v0, 0.0
        for k in range(200):
            acc = a if k < SUBSTEPS_PER_PERIOD else -self.backup_brake_mps2
            x += v * dt
            v = min(max(v + acc * dt, 0.0), 20.0)
            t += dt
            tl = min(t, vl / self.leader_brake_mps2)
            xl = gap0 + vl * tl - 0.5 * self.leader_brake_mps2 * tl * tl
            if xl - x < self.clearance_m:
                return False
            if k >= SUBSTEPS_PER_PERIOD and v <= 0.0:
                return True
        return True

    def command(self, world: WorldState) -> tuple[float, float]:
        c = self.orca.config
        ty = (c.target_lane if c.target_lane is not None else round(world.ego.y_m / c.lane_width_m)) * c.lane_width_m
        return (self._accel(world, ty), self.steering(world))

    def _accel(self, world: WorldState, ty: float) -> float:
        """The largest acceleration that keeps the clearance to every vehicle ahead overlapping
        the ego's lateral band or the lane centred at ``ty``."""
        ego, w = world.ego, self.orca.config.lane_width_m
        ahead = [o for o in world.others if o.x_m > ego.x_m
                 and (abs(o.y_m - ego.y_m) < (o.width_m + ego.width_m) / 2 + 0.5 or abs(o.y_m - ty) < w / 2)]
        lo, hi = self.limits.accel_min_mps2, self.limits.accel_max_mps2

        def ok(a: float) -> bool:
            return all(self._ok(a, ego.speed_mps, (o.x_m - o.length_m / 2) - (ego.x_m + ego.length_m / 2),
                                max(o.speed_mps, 0.0)) for o in ahead)

        if ok(hi):
            a = hi
        elif not ok(lo):
            a = lo
        else:
            for _ in range(30):
                mid = 0.5 * (lo + hi)
                lo, hi = (mid, hi) if ok(mid) else (lo, mid)
            a = lo
        return a


class ExactOrcaSteering(ExactFollower):
    """``ExactFollower``'s acceleration on ORCA-Drive's steering (its lane choice and
    overtaking); the vehicles ahead that count are those overlapping the ego's lateral band or
    the lane ORCA-Drive prefers."""

    name = "exact-orca-steering"

    def steering(self, world: WorldState) -> float:
        return float(self.orca.decide(world).command[1])

    def command(self, world: WorldState) -> tuple[float, float]:
        steer = self.steering(world)  # updates ORCA-Drive's phase first
        lane = self.orca.preferred_lane(world)
        return (self._accel(world, lane * self.orca.config.lane_width_m), steer)


class ExactFollowerLeader5(ExactFollower):
    """``ExactFollower`` if a leader braked at most 5 m/s² (as the ego): what the 6 m/s²
    premise costs on this path (not a premise the project holds: highway-env's IDM brakes at 6)."""

    name = "exact-follower-leader-5"
    leader_brake_mps2 = 5.0


class ExactFollowerLeader3(ExactFollower):
    """``ExactFollower`` if a leader braked at most 3 m/s² (IDM's comfortable deceleration
    scale): its collisions, if any, are the premise failing in this traffic."""

    name = "exact-follower-leader-3"
    leader_brake_mps2 = 3.0


def summary(paths: list[str], baseline: str) -> str:
    """A Markdown table: per row and density, the episodes, target lane, collisions, speed,
    ORCA-Drive alone's speed on the same seeds (from ``baseline``), their ratio (over every
    episode, and over the collision-free ones: a crash ends an episode early, at speed), the
    speed over the first 20 s, and the time per source for monitor rows."""

    def load(p: str) -> list[dict]:
        with open(p) as fh:
            return [json.loads(line) for line in fh if line.strip()]

    orca: dict[float, dict[int, dict]] = collections.defaultdict(dict)
    for r in load(baseline):
        if r["controller"] == "orca-drive":
            orca[r["density"]][r["seed"]] = r
    by: dict[tuple[str, float], dict[int, dict]] = collections.defaultdict(dict)
    for p in paths:
        for r in load(p):
            by[(r["controller"], r["density"])][r["seed"]] = r
    rows = ["| row | d | episodes | target lane | collisions [ego-caused] | speed m/s | ORCA-Drive alone m/s | ratio "
            "| ratio, collision-free episodes | first 20 s m/s (ORCA-Drive) | time per source |",
            "|---|---|---|---|---|---|---|---|---|---|---|"]
    for (c, d), eps in sorted(by.items()):
        seeds = sorted(s for s in eps if s in orca[d])
        if not seeds:
            continue
        n = len(seeds)

        def mean(key: str, src: dict[int, dict], ss: list[int] = seeds) -> float:
            return sum(src[s][key] for s in ss) / len(ss)

        free = [s for s in seeds if not eps[s]["collided"]]
        r_free = mean("avg_speed_mps", eps, free) / mean("avg_speed_mps", orca[d], free) if free else math.nan
        col = sum(bool(eps[s]["collided"]) for s in seeds)
        ego = sum(bool(eps[s]["collided"] and eps[s]["ego_caused"]) for s in seeds)
        tl = sum(bool(eps[s]["reached_target_lane"]) for s in seeds)
        src: collections.Counter[str] = collections.Counter()
        for s in seeds:
            for k, v in ((eps[s].get("extra") or {}).get("by_source") or {}).items():
                src[k] += v["steps"]
        tot = sum(src.values())
        per = ", ".join(f"{k} {100 * v / tot:.0f} %" for k, v in src.most_common()) if tot else "—"
        sp, so = mean("avg_speed_mps", eps), mean("avg_speed_mps", orca[d])
        rows.append(f"| {c.split(':')[-1]} | {d:g} | {n} | {100 * tl / n:.0f} % | {col} [{ego}] | {sp:.2f} | {so:.2f} "
                    f"| {sp / so:.3f} | {r_free:.3f} | {mean('speed_first20_mps', eps):.2f} "
                    f"({mean('speed_first20_mps', orca[d]):.2f}) | {per} |")
    return "\n".join(rows)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m rta.controllers.experimental",
                                 description="Summary of ceiling campaigns against ORCA-Drive alone")
    ap.add_argument("episodes", nargs="+", help="episodes.jsonl files of the campaigns")
    ap.add_argument("--baseline", required=True, help="an episodes.jsonl with ORCA-Drive alone on the same seeds")
    args = ap.parse_args(argv)
    print(summary(args.episodes, args.baseline))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
