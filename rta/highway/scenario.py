"""The paper's Table II scenario on highway-env's ``highway-v0`` (``HighwayEnv``).

``make_env(density, seed, **overrides)`` builds it: 3 lanes of 4 m, ego at 20 m/s in an outer
lane (chosen by the seed), the middle lane as target, other vehicles (IDM/MOBIL) at 15 m/s,
``ContinuousAction`` with acceleration ±5 m/s², steering ±π/6 and speed range [0, 20] m/s
(Table II's V_max), policy 2 Hz, simulation 10 Hz, 200 policy steps at most, and
``vehicles_density = density``.

Layout rule (Theorem 1's condition (1), s0 in phi_safe and recoverable by braking): the
vehicles are placed as highway-env places them (``create_random``, every other vehicle ahead
of the ego at the density's spacing), then, in order of distance ahead, any vehicle for which
``SafetySpec.initial_state_ok`` or the certified backup's check (``Certifier.recoverable``
from the start, under the assumptions) fails is moved forward along its lane by the deficit,
together with every vehicle ahead of it (so spacings ahead are kept). The check is the spec's own (RSS
safe following gap + clearance), not a hand-tuned distance, and the result is deterministic
per seed.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from highway_env import utils
from highway_env.envs.highway_env import HighwayEnv
from highway_env.vehicle.kinematics import Vehicle

from reach.errors import InvalidInputError, UnknownOptionError
from rta.constants import (
    ACCEL_MAX_MPS2,
    ACCEL_MIN_MPS2,
    EGO_SPEED_RANGE_MPS,
    LANES,
    POLICY_FREQUENCY_HZ,
    SIMULATION_FREQUENCY_HZ,
    STEERING_MAX_RAD,
    TARGET_LANE,
)

__all__ = ["TableIIHighwayEnv", "make_env", "env_from_world", "TABLE2_CONFIG", "scenario_keys"]

TABLE2_CONFIG: dict[str, Any] = {
    "lanes_count": LANES,
    "vehicles_count": 24,
    "vehicles_density": 1.5,
    "duration": 100,  # s: 200 policy steps at 2 Hz
    "policy_frequency": POLICY_FREQUENCY_HZ,
    "simulation_frequency": SIMULATION_FREQUENCY_HZ,
    "ego_spacing": 2,
    "initial_lane_id": None,
    "action": {
        "type": "ContinuousAction",
        "acceleration_range": [ACCEL_MIN_MPS2, ACCEL_MAX_MPS2],
        "steering_range": [-STEERING_MAX_RAD, STEERING_MAX_RAD],
        "speed_range": list(EGO_SPEED_RANGE_MPS),
        "longitudinal": True,
        "lateral": True,
        "clip": True,
    },
    "observation": {"type": "Kinematics"},
    "other_vehicles_type": "highway_env.vehicle.behavior.IDMVehicle",
    "offroad_terminal": False,
    # scenario keys of this project
    "ego_speed": 20.0,
    "others_speed": 15.0,
    "target_lane": TARGET_LANE,
    "ego_lane": None,  # None: an outer lane chosen by the seed
    "safe_initial_state": True,
    "blocked_lane": False,  # the paper's Fig. 5: crashed vehicles stand in the ego's lane ahead
    "blocked_lane_ahead_m": 70.0,
}

_OWN_KEYS = ("ego_speed", "others_speed", "target_lane", "ego_lane", "safe_initial_state", "blocked_lane",
             "blocked_lane_ahead_m")


class TableIIHighwayEnv(HighwayEnv):
    """``highway-v0`` with the Table II layout (see the module docstring)."""

    @classmethod
    def default_config(cls) -> dict:
        cfg = super().default_config()
        utils.update_config(cfg, dict(TABLE2_CONFIG))
        return cfg

    def _create_vehicles(self) -> None:
        cfg = self.config
        rng = self.np_random
        lanes = cfg["lanes_count"]
        lane_id = cfg["ego_lane"]
        if lane_id is None:
            lane_id = int(rng.choice([0, lanes - 1]))
        other_type = utils.class_from_path(cfg["other_vehicles_type"])
        ego0 = Vehicle.create_random(
            self.road, speed=float(cfg["ego_speed"]), lane_id=lane_id, spacing=cfg["ego_spacing"]
        )
        ego = self.action_type.vehicle_class(self.road, ego0.position, ego0.heading, ego0.speed)
        self.controlled_vehicles = [ego]
        self.road.vehicles.append(ego)
        for _ in range(int(cfg["vehicles_count"])):
            v = other_type.create_random(
                self.road, speed=float(cfg["others_speed"]), spacing=1 / cfg["vehicles_density"]
            )
            v.randomize_behavior()
            self.road.vehicles.append(v)
        if cfg["blocked_lane"]:
            self._block_ego_lane(float(cfg["blocked_lane_ahead_m"]))
        if cfg["safe_initial_state"]:
            self._make_initial_state_safe()

    def _block_ego_lane(self, ahead_m: float) -> None:
        """The paper's crashed-vehicle scenario: two crashed, standing vehicles one behind the other
        ahead of the ego, in its lane (the others of that lane between are removed)."""
        ego = self.vehicle
        lane = ego.lane_index
        x_block = float(ego.position[0]) + ahead_m
        y = float(ego.position[1])
        keep = [v for v in self.road.vehicles if v is ego or v.lane_index != lane
                or not (ego.position[0] < v.position[0] < x_block + 15.0)]
        self.road.vehicles[:] = keep
        for dx in (0.0, 6.0):
            v = Vehicle(self.road, [x_block + dx, y], 0.0, 0.0)
            v.crashed = True
            self.road.vehicles.append(v)

    def _make_initial_state_safe(self) -> None:
        from rta.certify import Certifier
        from rta.highway.adapter import world_from_env
        from rta.spec import SafetySpec

        spec = SafetySpec(lanes=self.config["lanes_count"])
        certifier = Certifier(spec=spec)
        for _ in range(4 * len(self.road.vehicles) + 10):
            world = world_from_env(self)
            verdict = spec.initial_state_ok(world)
            if verdict.ok:
                # and the certified backup from it (the monitor's invariant from the first decision)
                _, verdict, _ = certifier.recoverable(certifier.world_set(world), None)
                if verdict.ok:
                    return
            viol = verdict.violation
            if viol is None or viol.vehicle < 0:
                return
            others = [v for v in self.road.vehicles if v is not self.vehicle]
            culprit = others[viol.vehicle]
            shift = max(viol.required_m - viol.gap_m, 0.0) + 0.25
            x0 = float(culprit.position[0])
            if x0 < self.vehicle.position[0]:
                # a vehicle overlapping from behind goes back, with every vehicle behind it
                moved = [v for v in others if v.position[0] <= x0]
                shift = -shift
            else:
                moved = [v for v in others if v.position[0] >= x0]
            for v in moved:
                v.position = v.position + np.array([shift, 0.0])
            for v in others:
                v.on_state_update()
        raise RuntimeError("TableIIHighwayEnv: could not make the initial state safe")


def scenario_keys() -> set[str]:
    """Every configuration key ``make_env`` accepts as an override."""
    return set(TableIIHighwayEnv.default_config())


def make_env(
    density: float = 1.5, seed: int | None = 0, render_mode: str | None = None, **overrides: Any
) -> TableIIHighwayEnv:
    """The Table II scenario, reset with ``seed`` (its layout is drawn from the seed).

    Args:
        density: highway-env ``vehicles_density`` (> 0; the paper uses 1, 1.5, 2).
        seed: the reset seed (``None``: unseeded).
        render_mode: highway-env's render mode (``"rgb_array"`` for frames).
        overrides: any highway-env or scenario config key (lower-case, as highway-env reads
            them); an unknown key raises :class:`UnknownOptionError`.
    """
    try:
        d = float(density)
    except (TypeError, ValueError):
        raise InvalidInputError(f"make_env: expected density a number, got {density!r}") from None
    if not math.isfinite(d) or d <= 0:
        raise InvalidInputError(f"make_env: expected density > 0, got {density!r}")
    known = scenario_keys()
    unknown = sorted(k for k in overrides if k not in known)
    if unknown:
        hint = [k for k in unknown if k.lower() in known]
        extra = f" (config keys are lower-case: {', '.join(k.lower() for k in hint)})" if hint else ""
        raise UnknownOptionError(
            f"make_env: unknown config keys {unknown}{extra}; expected some of {sorted(known)}"
        )
    cfg = dict(overrides)
    cfg["vehicles_density"] = d
    act = cfg.get("action", TABLE2_CONFIG["action"])
    if not isinstance(act, dict) or act.get("type") != "ContinuousAction":
        raise InvalidInputError(
            "make_env: expected action type 'ContinuousAction', got "
            f"{act.get('type') if isinstance(act, dict) else act!r}"
        )
    env = TableIIHighwayEnv(config=cfg, render_mode=render_mode)
    env.reset(seed=seed)
    return env


def env_from_world(
    world: Any, *, others_type: str = "highway_env.vehicle.behavior.IDMVehicle", **overrides: Any
) -> TableIIHighwayEnv:
    """A Table II environment whose road holds exactly the vehicles of ``world`` (a
    :class:`rta.WorldState`): the ego with its state, every other vehicle as an IDM/MOBIL
    vehicle (desired speed its current speed; crashed ones stay crashed). Used to replay
    counterexamples of the proof obligations, which start from a chosen state."""
    from rta.world import WorldState

    if not isinstance(world, WorldState):
        raise InvalidInputError(f"env_from_world: expected a WorldState, got {type(world).__name__}")
    env = make_env(1.0, seed=0, vehicles_count=0, safe_initial_state=False, **overrides)
    base = env.unwrapped
    ego = base.vehicle
    e = world.ego
    ego.position = np.array([e.x_m, e.y_m], dtype=float)
    ego.heading, ego.speed = float(e.heading_rad), float(e.speed_mps)
    ego.on_state_update()
    cls = utils.class_from_path(others_type)
    for o in world.others:
        if o.crashed:
            v = Vehicle(base.road, [o.x_m, o.y_m], o.heading_rad, o.speed_mps)
            v.crashed = True
        else:
            v = cls(base.road, [o.x_m, o.y_m], o.heading_rad, o.speed_mps, target_speed=o.speed_mps)
        v.LENGTH, v.WIDTH = o.length_m, o.width_m
        base.road.vehicles.append(v)
    base.time = float(world.time_s)
    return env
