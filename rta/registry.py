"""One controller registry: every controller a command line, a trace, a campaign or a proof
names, built from one place.

* names (:func:`make`): the built-ins ``orca-drive``, ``dummy-slow``, ``dummy-aggressive``,
  ``ppo``, ``ppo-fast``, ``ppo-shield``, ``idm-mobil``, ``avo``, ``dqn-idm``, ``toward-nearest``;
  ``simplex/<ac>[+filter]`` (the monitor with that AC); ``module:attr`` (a user's controller, or
  a factory called with no argument);
* spec dicts (:func:`controller_from_spec`, what traces store; :func:`controller_spec` is the
  inverse): ``constant``, ``bang-bang``, ``toward-nearest``, ``ppo``, ``noisy``,
  ``orca-drive``, ``import``.

No test dependency: the proofs and the command line import it without hypothesis.
"""

from __future__ import annotations

import importlib
import math
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from reach import Interval
from reach.errors import InvalidInputError
from rta.constants import POLICY_PERIOD_S
from rta.controllers.base import ActuatorLimits, ConstantController
from rta.world import WorldSet, WorldState

__all__ = ["BangBang", "TowardNearest", "NoisyController", "controller_from_spec", "controller_spec", "make",
           "spec_from_name", "BUILTINS", "ADVANCED", "import_object"]


@dataclass(frozen=True)
class BangBang:
    """Alternates two commands every ``every`` decisions (counted from the world's time)."""

    first: tuple[float, float]
    second: tuple[float, float]
    every: int = 2
    name: str = "bang-bang"
    command_set_ignores_world = True

    def command(self, world: WorldState) -> tuple[float, float]:
        k = int(round(world.time_s / POLICY_PERIOD_S))
        return self.first if (k // self.every) % 2 == 0 else self.second

    def command_set(self, world_set: WorldSet) -> Interval:
        """Exact hull of the two commands."""
        lo = np.minimum(self.first, self.second)
        hi = np.maximum(self.first, self.second)
        return Interval(lo, hi)


@dataclass(frozen=True)
class TowardNearest:
    """Adversarial: full throttle, steering toward the nearest other vehicle."""

    limits: ActuatorLimits = ActuatorLimits()
    name: str = "toward-nearest"
    command_set_ignores_world = True

    def command(self, world: WorldState) -> tuple[float, float]:
        ego = world.ego
        if not world.others:
            return (self.limits.accel_max_mps2, 0.0)
        o = world.nearest_others(1)[0]
        ang = math.atan2(o.y_m - ego.y_m, max(o.x_m - ego.x_m, 1.0)) - ego.heading_rad
        s = float(np.clip(2.0 * ang, -self.limits.steering_max_rad, self.limits.steering_max_rad))
        return (self.limits.accel_max_mps2, s)

    def command_set(self, world_set: WorldSet) -> Interval:
        """Full throttle, any steering (sound)."""
        return Interval([self.limits.accel_max_mps2, -self.limits.steering_max_rad],
                        [self.limits.accel_max_mps2, self.limits.steering_max_rad])


@dataclass(frozen=True)
class NoisyController:
    """``base``'s command plus bounded, seeded noise (uniform in ``±width``), clipped to the
    actuator box. Its ``command_set`` is ``base.command_set`` widened by ``width`` (sound)."""

    base: Any
    width: tuple[float, float] = (1.0, 0.05)
    seed: int = 0
    limits: ActuatorLimits = ActuatorLimits()

    def __post_init__(self) -> None:
        if len(self.width) != 2 or min(self.width) < 0 or not all(math.isfinite(w) for w in self.width):
            raise InvalidInputError(f"NoisyController: expected width (accel, steering) >= 0, got {self.width!r}")

    @property
    def name(self) -> str:
        return f"{getattr(self.base, 'name', 'ac')}+noise"

    @property
    def command_set_ignores_world(self) -> bool:
        return bool(getattr(self.base, "command_set_ignores_world", False))

    def command(self, world: WorldState) -> tuple[float, float]:
        a, s = self.base.command(world)
        k = int(round(world.time_s / POLICY_PERIOD_S))
        na, ns = np.random.default_rng([self.seed, k]).uniform(-1.0, 1.0, size=2) * np.asarray(self.width)
        lim = self.limits
        return (float(np.clip(a + na, lim.accel_min_mps2, lim.accel_max_mps2)),
                float(np.clip(s + ns, -lim.steering_max_rad, lim.steering_max_rad)))

    def command_set(self, world_set: WorldSet) -> Interval:
        box = self.base.command_set(world_set).interval_hull()
        w = np.asarray(self.width, dtype=float)
        full = self.limits.box()
        return Interval(np.clip(box.lower - w, full.lower, full.upper), np.clip(box.upper + w, full.lower, full.upper))


def controller_from_spec(spec: dict[str, Any]) -> Any:
    """A controller from its spec dict (what traces store). Kinds: ``constant`` (``accel``,
    ``steering``), ``bang-bang`` (``first``, ``second``, ``every``), ``toward-nearest``,
    ``ppo`` (optional ``weights``), ``noisy`` (``base`` spec, ``width``, ``seed``),
    ``orca-drive``, ``import`` (``path`` = ``module:attr``, a controller or a factory)."""
    if not isinstance(spec, dict) or "kind" not in spec:
        raise InvalidInputError(f"controller_from_spec: expected a dict with 'kind', got {spec!r}")
    kind = spec["kind"]
    try:
        if kind == "constant":
            return ConstantController(
                str(spec.get("name", "constant")), float(spec["accel"]), float(spec.get("steering", 0.0))
            )
        if kind == "bang-bang":
            return BangBang(tuple(spec["first"]), tuple(spec["second"]), int(spec.get("every", 2)))
        if kind == "toward-nearest":
            return TowardNearest()
        if kind == "ppo":
            from rta.learning.controller import AttentionPPO

            return AttentionPPO.load(spec["weights"]) if spec.get("weights") else AttentionPPO.load_default()
        if kind == "noisy":
            return NoisyController(controller_from_spec(spec["base"]), tuple(spec.get("width", (1.0, 0.05))),
                                   int(spec.get("seed", 0)))
        if kind == "orca-drive":
            from rta.controllers import OrcaDrive

            return OrcaDrive()
        if kind == "mlp":
            from rta.learning.mlp_policy import MLPPolicy

            return MLPPolicy.load(spec["weights"], method=spec.get("method"))
        if kind == "import":
            return import_object(str(spec["path"]), "controller_from_spec")
    except KeyError as exc:
        raise InvalidInputError(f"controller_from_spec: spec {spec!r} lacks key {exc}") from None
    raise InvalidInputError(
        f"controller_from_spec: unknown kind {kind!r}; expected constant, bang-bang, toward-nearest, ppo, noisy, "
        "orca-drive, "
        "mlp, import"
    )


def controller_spec(ctrl: Any) -> dict[str, Any]:
    """The spec dict of a controller built by :func:`controller_from_spec` (inverse)."""
    from rta.learning.controller import DEFAULT_WEIGHTS, AttentionPPO

    if isinstance(ctrl, ConstantController):
        return {"kind": "constant", "name": ctrl.name, "accel": ctrl.accel_mps2, "steering": ctrl.steering_rad}
    if isinstance(ctrl, BangBang):
        return {"kind": "bang-bang", "first": list(ctrl.first), "second": list(ctrl.second), "every": ctrl.every}
    if isinstance(ctrl, TowardNearest):
        return {"kind": "toward-nearest"}
    if isinstance(ctrl, NoisyController):
        return {"kind": "noisy", "base": controller_spec(ctrl.base), "width": list(ctrl.width), "seed": ctrl.seed}
    if isinstance(ctrl, AttentionPPO):
        w = getattr(ctrl, "weights_path", None)
        return {"kind": "ppo"} if w is None or str(w) == str(DEFAULT_WEIGHTS) else {"kind": "ppo", "weights": str(w)}
    if type(ctrl).__name__ == "OrcaDrive":
        return {"kind": "orca-drive"}
    if type(ctrl).__name__ == "MLPPolicy" and getattr(ctrl, "weights_path", None) is not None:
        return {"kind": "mlp", "weights": str(ctrl.weights_path), "method": ctrl.method}
    raise InvalidInputError(f"controller_spec: no spec for {type(ctrl).__name__}; use kind 'import' with module:attr")




def import_object(path: str, where: str = "make") -> Any:
    """``module:attr`` on the Python path: a controller, or a factory (a class or a callable
    without ``command``) called with no argument."""
    mod, sep, attr = path.partition(":")
    if not sep or not mod or not attr:
        raise InvalidInputError(f"{where}: expected module:attr, got {path!r}")
    try:
        obj = getattr(importlib.import_module(mod), attr)
    except (ImportError, AttributeError) as exc:
        raise InvalidInputError(f"{where}: cannot import {path!r} (expected module:attr on the Python path): "
                                f"{type(exc).__name__}: {exc}") from None
    try:
        ctrl = obj() if isinstance(obj, type) or (callable(obj) and not hasattr(obj, "command")) else obj
    except Exception as exc:
        raise InvalidInputError(
            f"{where}: {path!r}: building the controller raised {type(exc).__name__}: {exc}"
        ) from None
    check_controller(ctrl, path, where)
    return ctrl


def check_controller(ctrl: Any, name: str = "controller", where: str = "make") -> None:
    """The controller protocol (docs/your_controller.md) checked on load: ``command`` (and
    ``command_set``, ``reset`` where present) callable; a controller that drives the
    environment itself (``decide``) needs no ``command``. One typed error naming the method."""
    if hasattr(ctrl, "decide") and callable(ctrl.decide):
        return
    if not callable(getattr(ctrl, "command", None)):
        raise InvalidInputError(f"{where}: {name!r} is not a controller: expected a method command(world) -> "
                                f"(accel_mps2, steering_rad), got {type(ctrl).__name__} without it")
    for meth in ("command_set", "reset"):
        if hasattr(ctrl, meth) and not callable(getattr(ctrl, meth)):
            raise InvalidInputError(
                f"{where}: {name!r}: expected {meth} to be a method, got {type(getattr(ctrl, meth)).__name__}"
            )
    # one probe call on a plain world: a wrong return type is caught here, not deep in a run
    from rta.world import VehicleState

    probe = WorldState(VehicleState(200.0, 4.0, 0.0, 15.0, lane=1), (VehicleState(240.0, 4.0, 0.0, 12.0, lane=1),))
    try:
        out = ctrl.command(probe)
        a, s = (float(x) for x in out)
    except Exception as exc:
        raise InvalidInputError(
            f"{where}: {name!r}: command(world) on a plain world (ego at 15 m/s, a leader 40 m "
            f"ahead) must return (accel_mps2, steering_rad), got {type(exc).__name__}: {exc}"
        ) from None
    if hasattr(ctrl, "reset") and callable(ctrl.reset):
        ctrl.reset()  # the probe leaves no state behind


def _orca() -> Any:
    from rta.controllers import OrcaDrive

    return OrcaDrive()


def _dummy_slow() -> Any:
    from rta.controllers import DUMMY_SLOW

    return DUMMY_SLOW


def _dummy_aggressive() -> Any:
    from rta.controllers import DUMMY_AGGRESSIVE

    return DUMMY_AGGRESSIVE


def _dqn_idm() -> Any:
    from rta.learning.dqn_idm import DqnIdm

    return DqnIdm.load_default()


def _avo() -> Any:
    from rta.controllers.avo import Avo

    return Avo()


def _idm_mobil() -> Any:
    from rta.highway.idm_mobil import IdmMobil

    return IdmMobil()


def _ppo() -> Any:
    from rta.learning.controller import AttentionPPO

    return AttentionPPO.load_default()


def _ppo_fast() -> Any:
    from rta.learning.controller import AttentionPPO

    return AttentionPPO.load_fast()


def _ppo_shield() -> Any:
    from rta.learning.controller import AttentionPPO

    return AttentionPPO.load_shield()


#: The built-in controllers by name (factories: each call builds a fresh one).
BUILTINS: dict[str, Callable[[], Any]] = {
    "orca-drive": _orca,
    "dummy-slow": _dummy_slow,
    "dummy-aggressive": _dummy_aggressive,
    "ppo": _ppo,
    "ppo-fast": _ppo_fast,
    "ppo-shield": _ppo_shield,
    "idm-mobil": _idm_mobil,
    "avo": _avo,
    "dqn-idm": _dqn_idm,
    "toward-nearest": TowardNearest,
}
#: The built-ins that can be the AC of ``simplex/<ac>``.
ADVANCED = ("dummy-slow", "dummy-aggressive", "ppo", "ppo-fast", "ppo-shield", "avo", "toward-nearest")


def make(name: str, horizon_periods: int = 4, intervention: str | None = None) -> Any:
    """A controller by name (module docstring); ``simplex/<ac>`` is the monitor with that AC
    (horizon k), ``simplex/<ac>+filter`` in filter mode (``intervention`` overrides),
    ``+bcfilter`` with the composite BC's guard filtering ORCA-Drive's command (its steering,
    the largest recoverable acceleration) before falling back to the backup; ``<ac>`` is a
    built-in AC, an MLP policy's ``.pt`` or ``module:attr``."""
    if not isinstance(name, str):
        raise InvalidInputError(f"make: expected a controller name, got {type(name).__name__}")
    if name.startswith("simplex/"):
        from rta.evaluation import SimplexController
        from rta.monitor import INTERVENTIONS

        adv, *opts = name.split("/", 1)[1].split("+")
        bc_filter = "bcfilter" in opts
        rest = [o for o in opts if o != "bcfilter"]
        mode = intervention or (rest[0] if rest else "switch")
        if (
            mode not in INTERVENTIONS
            or len(rest) > 1
            or (adv not in ADVANCED and ":" not in adv and not _mlp_weights(adv))
        ):
            raise InvalidInputError(f"make_controller: expected simplex/<one of {list(ADVANCED)}, an MLP policy's .pt "
                                    f"or module:attr>[+filter][+bcfilter], got {name!r}")
        ac = make(adv) if adv not in BUILTINS else BUILTINS[adv]()
        return SimplexController(ac, horizon_periods=horizon_periods, intervention=mode, bc_filter=bc_filter)
    if name in BUILTINS:
        return BUILTINS[name]()
    if _mlp_weights(name):
        from rta.learning.mlp_policy import MLPPolicy

        return MLPPolicy.load(name)
    if ":" in name:
        return import_object(name, "make_controller")
    raise InvalidInputError(
        f"make_controller: expected one of {sorted(BUILTINS)}, simplex/<ac> or module:attr, got {name!r}"
    )


_NAMED_SPECS: dict[str, dict[str, Any]] = {
    "orca-drive": {"kind": "orca-drive"},
    "ppo": {"kind": "ppo"},
    "dummy-slow": {"kind": "constant", "name": "dummy-slow", "accel": 0.5, "steering": 0.0},
    "dummy-aggressive": {"kind": "constant", "name": "dummy-aggressive", "accel": 5.0, "steering": 0.0},
    "toward-nearest": {"kind": "toward-nearest"},
}


def _mlp_weights(name: str) -> bool:
    """Whether ``name`` is the weights file of an :class:`~rta.learning.mlp_policy.MLPPolicy`
    (a ``.pt`` file with its ``.pt.json`` description beside it)."""
    return name.endswith(".pt") and Path(name + ".json").exists()


def spec_from_name(name: str, where: str = "verify") -> dict[str, Any]:
    """The spec dict of a named controller: one of ``orca-drive``, ``ppo``, ``dummy-slow``,
    ``dummy-aggressive``, ``toward-nearest``, a user's MLP policy (``path/policy.pt``, saved by
    ``MLPPolicy.save``), or ``module:attr``."""
    if name in _NAMED_SPECS:
        return dict(_NAMED_SPECS[name])
    if _mlp_weights(name):
        return {"kind": "mlp", "weights": name}
    if ":" in name:
        return {"kind": "import", "path": name}
    raise InvalidInputError(f"{where}: expected --controller one of {sorted(_NAMED_SPECS)}, an MLP policy's .pt file "
                            f"(with its .pt.json) or module:attr, got {name!r}")
