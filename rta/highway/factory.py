"""One factory for highway-env's driving environments (:func:`make`) and what the shield models
of each (:func:`support`).

The ids read are those of highway-env 1.12.2: ``highway-v0`` (no ``highway-v1`` is registered),
``exit-v0``, ``merge-v0``, ``roundabout-v0``, ``racetrack-v0``, ``intersection-v0`` and
``u-turn-v0``, and the ``-v1`` ids it registers beside them: ``exit-v1``, ``merge-v1``,
``roundabout-v1``, ``racetrack-v1`` and ``u-turn-v1`` (the same roads with 1.12's
connected-lane neighbour search) and ``intersection-v1`` (``ContinuousIntersectionEnv``).

The rewards. Some of highway-env's reward terms assume meta-actions: ``merge`` and
``roundabout`` compute ``lane_change_reward`` as ``action in [0, 2]`` (the indices of LANE_LEFT and
LANE_RIGHT), which raises on a continuous action's array; ``racetrack`` computes
``action_reward`` as ``np.linalg.norm(action)``, a magnitude a meta-action's index does not have.
:func:`make` builds each environment as a subclass of highway-env's own class that overrides
``_rewards`` only (never the dynamics, the observation or the termination): every other term is
highway-env's, and the action-kind terms (:data:`ACTION_TERMS`) are

- ``lane_change_reward``: meta, whether the action is LANE_LEFT or LANE_RIGHT (by name, so also
  right for an action set without the lateral actions); continuous, 0 (no discrete lane change);
- ``action_reward``: continuous, ``np.linalg.norm(action)`` (highway-env's); meta, 0.

For continuous actions, an environment whose default observation reads the meta-action's speeds
(:data:`META_OBSERVATIONS`: u-turn's ``TimeToCollision``) observes ``Kinematics`` instead, unless
``config`` names an observation. For meta-actions on racetrack, whose ``_make_vehicles`` calls
``vehicle_class.make_on_lane`` (a ``functools.partial`` in highway-env 1.12.2 has none), the
ego's class is highway-env's ``MDPVehicle`` with the configured target speeds as its default.

The rest of each environment (``_reward``'s weights and normalisation, ``info["rewards"]``) reads
these terms through ``_rewards`` as highway-env does.
"""

from __future__ import annotations

import copy
import dataclasses
import functools
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from reach.errors import InvalidInputError, UnknownOptionError

__all__ = ["ENV_IDS", "ACTION_TERMS", "make", "support", "Support"]

#: the environments :func:`make` builds
ENV_IDS = ("highway-v0", "exit-v0", "exit-v1", "merge-v0", "merge-v1", "roundabout-v0", "roundabout-v1",
           "racetrack-v0", "racetrack-v1", "intersection-v0", "intersection-v1", "u-turn-v0", "u-turn-v1")
ACTIONS = ("continuous", "meta")
#: the reward terms whose value depends on the action's kind (overridden, see the module's text)
ACTION_TERMS = ("lane_change_reward", "action_reward")
#: observations that read the ego's meta-action speeds (``TimeToCollision``'s grid reads
#: ``vehicle.target_speeds``, which the continuous ego has not): replaced by ``Kinematics`` for
#: continuous actions unless ``config`` names an observation (u-turn's default)
META_OBSERVATIONS = ("TimeToCollision",)
#: a meta-action index that is neither lane change (IDLE in the full set): what highway-env's own
#: ``_rewards`` is called with, its action-kind terms then replaced
_NEUTRAL_ACTION = 1


def _action_terms(env: Any, action: Any) -> dict[str, Any]:
    from highway_env.envs.common.action import DiscreteMetaAction

    at = env.action_type
    if isinstance(at, DiscreteMetaAction):
        name = at.actions.get(int(np.asarray(action).reshape(-1)[0]))
        return {"lane_change_reward": name in ("LANE_LEFT", "LANE_RIGHT"), "action_reward": 0.0}
    return {"lane_change_reward": False, "action_reward": float(np.linalg.norm(np.asarray(action, dtype=float)))}


@functools.cache
def _mdp_vehicle(target_speeds: tuple[float, ...]) -> type:
    """highway-env's ``MDPVehicle`` with ``target_speeds`` as its default (the same dynamics)."""
    from highway_env.vehicle.controller import MDPVehicle

    return type("MDPVehicle", (MDPVehicle,), {"DEFAULT_TARGET_SPEEDS": np.array(target_speeds, dtype=float),
                                              "__module__": __name__})


@functools.cache
def _class_vehicle_meta_action() -> type:
    """``DiscreteMetaAction`` whose ``vehicle_class`` is a class, not highway-env's
    ``functools.partial(MDPVehicle, target_speeds=...)``: racetrack's ``_make_vehicles`` calls
    ``vehicle_class.make_on_lane``, which a partial lacks (highway-env 1.12.2 cannot build
    racetrack with meta-actions otherwise)."""
    from highway_env.envs.common.action import DiscreteMetaAction

    class ClassVehicleMetaAction(DiscreteMetaAction):
        @property
        def vehicle_class(self) -> Any:
            return _mdp_vehicle(tuple(float(v) for v in self.target_speeds))

    ClassVehicleMetaAction.__module__ = __name__
    return ClassVehicleMetaAction


@functools.cache
def _env_subclass(cls: type) -> type:
    """``cls`` with ``_rewards`` computed for either kind of action (see the module's text); for
    racetrack, meta-actions' ego built as a class (:func:`_class_vehicle_meta_action`)."""
    from highway_env.envs.common.action import DiscreteMetaAction
    from highway_env.envs.racetrack_env import RacetrackEnv

    def _rewards(self: Any, action: Any) -> dict[str, Any]:
        terms = dict(cls._rewards(self, _NEUTRAL_ACTION))
        own = _action_terms(self, action)
        for name in ACTION_TERMS:
            if name in terms:
                terms[name] = own[name]
        return terms

    body: dict[str, Any] = {"_rewards": _rewards, "__module__": __name__,
                            "__doc__": f"highway-env's {cls.__name__}, its rewards read for either action kind "
                                       "(rta.highway.factory)."}
    if issubclass(cls, RacetrackEnv):
        def define_spaces(self: Any) -> None:
            cls.define_spaces(self)
            if type(self.action_type) is DiscreteMetaAction:
                self.action_type.__class__ = _class_vehicle_meta_action()

        body["define_spaces"] = define_spaces
    return type(cls.__name__, (cls,), body)


def _action_config(default: Mapping[str, Any], action: str, given: Any) -> dict[str, Any]:
    want = "ContinuousAction" if action == "continuous" else "DiscreteMetaAction"
    out = dict(default) if default.get("type") == want else {"type": want}
    if action == "continuous":
        out.update(longitudinal=True, lateral=True)
    elif "target_speeds" in default and "target_speeds" not in out:
        out["target_speeds"] = default["target_speeds"]
    if given is not None:
        if not isinstance(given, Mapping):
            raise InvalidInputError(f"rta.highway.make: expected config['action'] a dict, got {type(given).__name__}")
        if given.get("type", want) != want:
            raise InvalidInputError(f"rta.highway.make: expected config['action']['type'] {want!r} with "
                                    f"action={action!r}, got {given['type']!r}")
        out.update(given)
    return out


def make(name: str, *, action: str = "continuous", config: Mapping[str, Any] | None = None,
         seed: int | None = None, render_mode: str | None = None) -> Any:
    """A highway-env environment ``name`` (one of :data:`ENV_IDS`) with continuous actions
    (``ContinuousAction``, both axes: what :class:`~rta.highway.SimplexShield` reads) or
    meta-actions (``DiscreteMetaAction``, the environment's own settings kept where it has
    them), its rewards read for either kind; ``config`` updates highway-env's defaults (its
    ``action`` entry is merged into the chosen kind's); ``seed`` resets it once (else it is
    returned unreset)."""
    import gymnasium as gym
    import highway_env  # noqa: F401  (registers the ids)

    if not isinstance(name, str) or name not in ENV_IDS:
        raise UnknownOptionError(f"rta.highway.make: expected name one of {', '.join(ENV_IDS)}, got {name!r}")
    if action not in ACTIONS:
        raise UnknownOptionError(f"rta.highway.make: expected action 'continuous' or 'meta', got {action!r}")
    if config is not None and not isinstance(config, Mapping):
        raise InvalidInputError(f"rta.highway.make: expected config a dict or None, got {type(config).__name__}")
    if seed is not None and (isinstance(seed, bool) or not isinstance(seed, int)):
        raise InvalidInputError(f"rta.highway.make: expected seed an int or None, got {seed!r}")
    spec = gym.spec(name)
    cls = spec.entry_point if callable(spec.entry_point) else gym.envs.registration.load_env_creator(spec.entry_point)
    sub = _env_subclass(cls)
    cfg = copy.deepcopy(dict(config or {}))
    defaults = cls.default_config()
    cfg["action"] = _action_config(defaults["action"], action, cfg.get("action"))
    if action == "continuous" and "observation" not in cfg and defaults["observation"].get("type") in META_OBSERVATIONS:
        cfg["observation"] = {"type": "Kinematics"}
    env = gym.make(dataclasses.replace(spec, entry_point=sub), config=cfg, render_mode=render_mode)
    if seed is not None:
        env.reset(seed=seed)
    return env


@dataclass(frozen=True)
class Support:
    """Whether :class:`~rta.highway.SimplexShield` models an environment today: its road
    (``road_from_env``: straight lanes along +x) and its action (``ContinuousAction``, both axes);
    ``reason`` names what it cannot model (``None`` when it models both)."""

    road: bool
    action: bool
    reason: str | None
    #: the lanes by class, as :class:`rta.road_network.NetworkRoad` reads them
    lane_kinds: Mapping[str, int]

    @property
    def ok(self) -> bool:
        return self.road and self.action

    def __bool__(self) -> bool:
        return self.ok


def support(env: Any) -> Support:
    """What the shield models of a reset ``env``: learn it before running."""
    from rta.highway.adapter import check_continuous_action, road_from_env
    from rta.highway.network import road_network
    from rta.road_network import NetworkRoad

    kinds = NetworkRoad.from_network(road_network(env, where="support"), where="support").kinds()
    reasons = []
    road_ok = action_ok = True
    try:
        road_from_env(env, where="SimplexShield")
    except InvalidInputError as e:
        road_ok = False
        curved = {k: n for k, n in kinds.items() if k != "StraightLane"}
        reasons.append(f"{e}" + (f" (lanes not straight: {curved})" if curved else ""))
    try:
        check_continuous_action(env)
    except InvalidInputError as e:
        action_ok = False
        reasons.append(f"SimplexShield: {e}")
    if not road_ok:
        # the first monitor on other roads (rta.network_monitor): merge-v0 and roundabout-v0
        from rta.highway.network_shield import _check_env

        try:
            _check_env(getattr(env, "unwrapped", env))
            reasons.append("rta.highway.network_shield.NetworkShield models this road (docs/roads.md: its guarantee "
                           "and what is not yet certified)")
        except (InvalidInputError, UnknownOptionError) as e:
            reasons.append(f"{e}")
    return Support(road_ok, action_ok, "; ".join(reasons) or None, kinds)
