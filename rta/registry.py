"""One controller registry: every controller a command line, a trace, a campaign or a proof
names, as a typed value, built from one place.

* :class:`ControllerSpec` ``(kind, params)``: one controller (the spec dicts traces store are
  its :meth:`~ControllerSpec.to_dict`); :class:`SimplexSpec` ``(ac, horizon_periods,
  intervention, bc_filter, progress_periods)``: the monitor with that AC.
* :data:`NAMES`: the one table of built-in names (``orca-drive``, ``dummy-slow``,
  ``dummy-aggressive``, ``ppo``, ``ppo-fast``, ``ppo-shield``, ``idm-mobil``, ``avo``,
  ``dqn-idm``, ``toward-nearest``); :data:`ADVANCED`, the ones that may be the AC of
  ``simplex/<ac>``.
* :func:`parse` reads every name a command takes into a spec: a built-in, an MLP policy's
  ``path/policy.pt`` (with its ``.pt.json``), ``module:attr`` (a user's controller, or a
  factory called with no argument), ``spec:{json}`` (any spec dict), and
  ``simplex/<ac>[+filter][+bcfilter][/k<K>][/p<P>|/poff]``; ``spec.name`` is the canonical
  name back (``parse(spec.name) == spec``).
* :func:`build` makes the controller of a spec (:func:`make`: of a name;
  :func:`controller_from_spec`: of a spec dict).

This module imports nothing of the evaluation (``rta.eval``) and no test dependency: the
proofs and the command line import it without hypothesis.
"""

from __future__ import annotations

import importlib
import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Union

from reach.errors import InvalidInputError
from rta.controllers.base import ConstantController
from rta.controllers.simple import BangBang, NoisyController, TowardNearest
from rta.simplex import HORIZON_PERIODS, INTERVENTIONS, PROGRESS_PERIODS
from rta.world import WorldState

__all__ = ["ControllerSpec", "SimplexSpec", "Spec", "NAMES", "ADVANCED", "BUILTINS", "HEADLINE_AC", "parse", "build",
           "make", "controller_from_spec", "controller_spec", "spec_from_name", "import_object", "check_controller",
           "BangBang", "TowardNearest", "NoisyController"]

#: every kind a :class:`ControllerSpec` may have
KINDS = ("constant", "bang-bang", "toward-nearest", "ppo", "noisy", "orca-drive", "mlp", "import", "idm-mobil")
#: the PPO policies shipped in the package, by the ``name`` of a ``ppo`` spec without ``weights``
_SHIPPED_PPO = ("ppo", "ppo-fast", "ppo-shield")


def _freeze(v: Any) -> Any:
    if isinstance(v, ControllerSpec):
        return v
    if isinstance(v, dict):
        return ControllerSpec.from_dict(v)
    if isinstance(v, (list, tuple)):
        return tuple(_freeze(x) for x in v)
    return v


def _thaw(v: Any) -> Any:
    if isinstance(v, ControllerSpec):
        return v.to_dict()
    if isinstance(v, tuple):
        return [_thaw(x) for x in v]
    return v


@dataclass(frozen=True)
class ControllerSpec:
    """One controller as a value: its ``kind`` (:data:`KINDS`) and its parameters (sorted
    ``(key, value)`` pairs; lists become tuples, a nested spec dict a :class:`ControllerSpec`)."""

    kind: str
    params: tuple[tuple[str, Any], ...] = field(default=())

    def __post_init__(self) -> None:
        if self.kind not in KINDS:
            raise InvalidInputError(f"controller_from_spec: unknown kind {self.kind!r}; expected "
                                    f"{', '.join(KINDS)}")
        items = dict(self.params) if not isinstance(self.params, dict) else self.params
        object.__setattr__(self, "params", tuple(sorted((str(k), _freeze(v)) for k, v in items.items())))

    @classmethod
    def of(cls, kind: str, **params: Any) -> ControllerSpec:
        return cls(kind, tuple(params.items()))

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> ControllerSpec:
        """From a spec dict (``{"kind": ..., **params}``, what traces store)."""
        if not isinstance(d, dict) or "kind" not in d:
            raise InvalidInputError(f"controller_from_spec: expected a dict with 'kind', got {d!r}")
        return cls(d["kind"], tuple((k, v) for k, v in d.items() if k != "kind"))

    def to_dict(self) -> dict[str, Any]:
        return {"kind": self.kind, **{k: _thaw(v) for k, v in self.params}}

    def get(self, key: str, default: Any = None) -> Any:
        return dict(self.params).get(key, default)

    @property
    def name(self) -> str:
        """The canonical name (:func:`parse` reads it back to this spec)."""
        for n, s in NAMES.items():
            if s == self:
                return n
        if self.kind == "import" and set(dict(self.params)) == {"path"}:
            return str(self.get("path"))
        if self.kind == "mlp" and set(dict(self.params)) == {"weights"} and _mlp_weights(str(self.get("weights"))):
            return str(self.get("weights"))
        return "spec:" + json.dumps(self.to_dict(), sort_keys=True, separators=(",", ":"))


@dataclass(frozen=True)
class SimplexSpec:
    """The monitor with an AC (ORCA-Drive the BC): ``horizon_periods`` k of Eq. (1),
    ``intervention`` (``switch``, the paper's, or ``filter``), ``bc_filter`` (the BC's guard
    filters ORCA-Drive's command before the backup) and the progress rule's
    ``progress_periods`` (``None``: off). The defaults are the configuration of every Table I
    campaign (``rta.simplex``: k = 1, switch, progress rule after 2 periods)."""

    ac: ControllerSpec
    horizon_periods: int = HORIZON_PERIODS
    intervention: str = "switch"
    bc_filter: bool = False
    progress_periods: int | None = PROGRESS_PERIODS

    def __post_init__(self) -> None:
        if not isinstance(self.ac, ControllerSpec):
            raise InvalidInputError(f"SimplexSpec: expected the AC as a ControllerSpec, got {self.ac!r}")
        if isinstance(self.horizon_periods, bool) or not isinstance(self.horizon_periods, int) \
                or self.horizon_periods < 1:
            raise InvalidInputError(
                f"SimplexSpec: expected horizon_periods an integer >= 1, got {self.horizon_periods!r}")
        if self.intervention not in INTERVENTIONS:
            raise InvalidInputError(f"SimplexSpec: expected intervention one of {list(INTERVENTIONS)}, "
                                    f"got {self.intervention!r}")
        p = self.progress_periods
        if p is not None and (isinstance(p, bool) or not isinstance(p, int) or p < 1):
            raise InvalidInputError(f"SimplexSpec: expected progress_periods an integer >= 1 or None, got {p!r}")

    def _base(self) -> str:
        return (f"simplex/{self.ac.name}" + ("" if self.intervention == "switch" else f"+{self.intervention}")
                + ("+bcfilter" if self.bc_filter else ""))

    def _progress(self) -> str:
        if self.progress_periods == PROGRESS_PERIODS:
            return ""
        return "/poff" if self.progress_periods is None else f"/p{self.progress_periods}"

    @property
    def name(self) -> str:
        """The canonical name: ``/k`` only where k is not the default."""
        k = "" if self.horizon_periods == HORIZON_PERIODS else f"/k{self.horizon_periods}"
        return self._base() + k + self._progress()

    @property
    def key(self) -> str:
        """The name with ``/k<K>`` always (what a campaign's ``episodes.jsonl`` records)."""
        return self._base() + f"/k{self.horizon_periods}" + self._progress()

    def to_dict(self) -> dict[str, Any]:
        return {"kind": "simplex", "ac": self.ac.to_dict(), "horizon_periods": self.horizon_periods,
                "intervention": self.intervention, "bc_filter": self.bc_filter,
                "progress_periods": self.progress_periods}


Spec = Union[ControllerSpec, SimplexSpec]

_C = ControllerSpec.of
#: The one table of built-in names.
NAMES: dict[str, ControllerSpec] = {
    "orca-drive": _C("orca-drive"),
    "dummy-slow": _C("constant", name="dummy-slow", accel=0.5, steering=0.0),
    "dummy-aggressive": _C("constant", name="dummy-aggressive", accel=5.0, steering=0.0),
    "ppo": _C("ppo"),
    "ppo-fast": _C("ppo", name="ppo-fast"),
    "ppo-shield": _C("ppo", name="ppo-shield"),
    "idm-mobil": _C("idm-mobil"),
    "avo": _C("import", path="rta.controllers.avo:Avo"),
    "dqn-idm": _C("import", path="rta.learning.dqn_idm:DqnIdm.load_default"),
    "toward-nearest": _C("toward-nearest"),
}
#: The built-ins that can be the AC of ``simplex/<ac>``.
ADVANCED = ("dummy-slow", "dummy-aggressive", "ppo", "ppo-fast", "ppo-shield", "avo", "toward-nearest")
#: The AC of the headline Table I row (``--controller simplex`` without ``--advanced``).
HEADLINE_AC = "ppo-shield"


def _mlp_weights(name: str) -> bool:
    """Whether ``name`` is the weights file of an :class:`~rta.learning.mlp_policy.MLPPolicy`
    (a ``.pt`` file with its ``.pt.json`` description beside it)."""
    return name.endswith(".pt") and Path(name + ".json").exists()


def _expected(where: str) -> str:
    return (f"{where}: expected one of {sorted(NAMES)}, an MLP policy's .pt file (with its .pt.json), module:attr, "
            f"spec:{{json}} or simplex/<one of {list(ADVANCED)}, a .pt or module:attr>[+filter][+bcfilter][/k<K>]")


def _parse_controller(name: str, where: str) -> ControllerSpec:
    if name in NAMES:
        return NAMES[name]
    if name.startswith("spec:"):
        try:
            d = json.loads(name[5:])
        except json.JSONDecodeError as exc:
            raise InvalidInputError(f"{where}: spec:{{json}} is not JSON: {exc}") from None
        return ControllerSpec.from_dict(d)
    if _mlp_weights(name):
        return _C("mlp", weights=name)
    if ":" in name and not name.startswith("simplex/"):
        mod, _, attr = name.partition(":")
        if mod and attr:
            return _C("import", path=name)
    raise InvalidInputError(_expected(where) + f", got {name!r}")


def parse(name: str, where: str = "make_controller", *, horizon_periods: int | None = None,
          intervention: str | None = None) -> Spec:
    """The spec of a name (module docstring). ``horizon_periods`` and ``intervention`` apply to
    a ``simplex/...`` name: the horizon where the name gives no ``/k``, the intervention in
    place of the name's."""
    if not isinstance(name, str):
        raise InvalidInputError(f"{where}: expected a controller name, got {type(name).__name__}")
    if not name.startswith("simplex/"):
        if intervention is not None:
            raise InvalidInputError(f"{where}: intervention applies to simplex/<ac> controllers, got {name!r}")
        return _parse_controller(name, where)
    body, k, p = name[len("simplex/"):], None, PROGRESS_PERIODS
    while True:  # trailing /k<K> and /p<P> (the AC's own name may hold slashes: a path)
        head, sep, tail = body.rpartition("/")
        if sep and tail[:1] == "k" and tail[1:].isdigit() and k is None:
            body, k = head, int(tail[1:])
        elif sep and tail == "poff":
            body, p = head, None
        elif sep and tail[:1] == "p" and tail[1:].isdigit():
            body, p = head, int(tail[1:])
        else:
            break
    adv, *opts = body.split("+")
    bc_filter = "bcfilter" in opts
    rest = [o for o in opts if o != "bcfilter"]
    mode = intervention or (rest[0] if rest else "switch")
    ok_ac = adv in ADVANCED or (":" in adv and adv not in NAMES) or _mlp_weights(adv) or adv.startswith("spec:")
    if mode not in INTERVENTIONS or len(rest) > 1 or (rest and rest[0] not in INTERVENTIONS) or not ok_ac:
        raise InvalidInputError(_expected(where) + f", got {name!r}")
    ac = _parse_controller(adv, where)
    if k is not None and k < 1:
        raise InvalidInputError(f"{where}: expected /k<K> with K >= 1, got {name!r}")
    horizon = k if k is not None else (HORIZON_PERIODS if horizon_periods is None else int(horizon_periods))
    return SimplexSpec(ac, horizon, mode, bc_filter, p)


def build(spec: Spec, where: str = "controller_from_spec") -> Any:
    """The controller of a spec (a fresh one per call)."""
    if isinstance(spec, SimplexSpec):
        from rta.simplex import SimplexController

        return SimplexController(build(spec.ac, where), horizon_periods=spec.horizon_periods,
                                 intervention=spec.intervention, bc_filter=spec.bc_filter,
                                 progress_periods=spec.progress_periods)
    if not isinstance(spec, ControllerSpec):
        raise InvalidInputError(f"{where}: expected a ControllerSpec or SimplexSpec, got {type(spec).__name__}")
    kind, p = spec.kind, dict(spec.params)
    try:
        if kind == "constant":
            return ConstantController(str(p.get("name", "constant")), float(p["accel"]), float(p.get("steering", 0.0)))
        if kind == "bang-bang":
            return BangBang(tuple(p["first"]), tuple(p["second"]), int(p.get("every", 2)))
        if kind == "toward-nearest":
            return TowardNearest()
        if kind == "ppo":
            return _ppo(p, where)
        if kind == "noisy":
            base = p["base"] if isinstance(p["base"], ControllerSpec) else ControllerSpec.from_dict(p["base"])
            return NoisyController(build(base, where), tuple(p.get("width", (1.0, 0.05))), int(p.get("seed", 0)))
        if kind == "orca-drive":
            from rta.controllers import OrcaDrive

            return OrcaDrive()
        if kind == "mlp":
            from rta.learning.mlp_policy import MLPPolicy

            return MLPPolicy.load(p["weights"], method=p.get("method"))
        if kind == "idm-mobil":
            from rta.highway.idm_mobil import IdmMobil

            return IdmMobil()
        # kind == "import" (the kinds are checked when the spec is made)
        return import_object(str(p["path"]), where)
    except KeyError as exc:
        raise InvalidInputError(f"{where}: spec {spec.to_dict()!r} lacks key {exc}") from None


def _ppo(p: dict[str, Any], where: str) -> Any:
    from rta.learning.controller import AttentionPPO

    if p.get("weights"):
        return AttentionPPO.load(p["weights"])
    name = p.get("name", "ppo")
    if name not in _SHIPPED_PPO:
        raise InvalidInputError(f"{where}: a ppo spec without weights names a shipped policy, one of "
                                f"{list(_SHIPPED_PPO)}, got {name!r}")
    return {"ppo": AttentionPPO.load_default, "ppo-fast": AttentionPPO.load_fast,
            "ppo-shield": AttentionPPO.load_shield}[name]()


def controller_from_spec(spec: dict[str, Any] | ControllerSpec) -> Any:
    """A controller from its spec dict (what traces store) or :class:`ControllerSpec`. Kinds:
    ``constant`` (``accel``, ``steering``), ``bang-bang`` (``first``, ``second``, ``every``),
    ``toward-nearest``, ``ppo`` (``weights``, or ``name`` one of the shipped ``ppo``,
    ``ppo-fast``, ``ppo-shield``), ``noisy`` (``base`` spec, ``width``, ``seed``),
    ``orca-drive``, ``mlp`` (``weights``, ``method``), ``idm-mobil``, ``import`` (``path`` =
    ``module:attr``, a controller or a factory)."""
    return build(spec if isinstance(spec, ControllerSpec) else ControllerSpec.from_dict(spec))


def controller_spec(ctrl: Any) -> dict[str, Any]:
    """The spec dict of a controller built by :func:`controller_from_spec` (inverse)."""
    from rta.learning.controller import DEFAULT_WEIGHTS, FAST_WEIGHTS, SHIELD_WEIGHTS, AttentionPPO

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
        shipped = {str(DEFAULT_WEIGHTS): "ppo", str(FAST_WEIGHTS): "ppo-fast", str(SHIELD_WEIGHTS): "ppo-shield"}
        if w is None or str(w) == str(DEFAULT_WEIGHTS):
            return {"kind": "ppo"}
        return {"kind": "ppo", "name": shipped[str(w)]} if str(w) in shipped else {"kind": "ppo", "weights": str(w)}
    if type(ctrl).__name__ == "OrcaDrive":
        return {"kind": "orca-drive"}
    if type(ctrl).__name__ == "IdmMobil":
        return {"kind": "idm-mobil"}
    if type(ctrl).__name__ == "MLPPolicy" and getattr(ctrl, "weights_path", None) is not None:
        return {"kind": "mlp", "weights": str(ctrl.weights_path), "method": ctrl.method}
    raise InvalidInputError(f"controller_spec: no spec for {type(ctrl).__name__}; use kind 'import' with module:attr")


def import_object(path: str, where: str = "make") -> Any:
    """``module:attr`` on the Python path (``attr`` may be dotted, ``Class.factory``): a
    controller, or a factory (a class or a callable without ``command``) called with no
    argument."""
    mod, sep, attr = path.partition(":")
    if not sep or not mod or not attr:
        raise InvalidInputError(f"{where}: expected module:attr, got {path!r}")
    try:
        obj: Any = importlib.import_module(mod)
        for part in attr.split("."):
            obj = getattr(obj, part)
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


def make(name: str, horizon_periods: int | None = None, intervention: str | None = None) -> Any:
    """A controller by name (:func:`parse`, then :func:`build`); ``horizon_periods`` and
    ``intervention`` apply to ``simplex/<ac>`` names (:func:`parse`)."""
    return build(parse(name, "make_controller", horizon_periods=horizon_periods, intervention=intervention),
                 "make_controller")


def spec_from_name(name: str, where: str = "verify") -> dict[str, Any]:
    """The spec dict of a named controller (one that a proof checks alone, not the monitor):
    every name of :func:`parse` but ``simplex/...``."""
    if isinstance(name, str) and name.startswith("simplex/"):
        raise InvalidInputError(f"{where}: expected --controller a controller, not the monitor: verify checks one "
                                f"controller (PO3 as the BC, PO4 as the AC behind the monitor with --horizon); for "
                                f"{name!r} name its AC, got {name!r}")
    spec = parse(name, where)
    assert isinstance(spec, ControllerSpec)
    return spec.to_dict()


def _builtin(name: str) -> Any:
    return lambda: build(NAMES[name], "make_controller")


#: The built-in controllers by name (factories: each call builds a fresh one; the old table).
BUILTINS = {n: _builtin(n) for n in NAMES}
