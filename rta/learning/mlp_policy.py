"""A user's own torch MLP policy as a controller, with a sound ``command_set`` by CROWN.

The policy is a ``torch.nn.Sequential`` of the layers :mod:`rta.learning.crown` bounds, fed
by a *declared* observation (:class:`Observation`: named features of the world, each divided
by a scale) and producing a normalised action in ``[-1, 1]^2`` (clipped, as highway-env's
``ContinuousAction`` and stable-baselines3 do), mapped to (accel_mps2, steering_rad) by the
actuator limits. ``command_set(world_set)`` bounds the observation over the world set
(:meth:`Observation.bounds`, sound: which vehicle is the leader may change over the set), the
network by ``method`` (``"crown"``, ``"deepz"`` or ``"ibp"``), then the clip and the map.
``input_set(S, world_set)`` returns the same bound as a :class:`reach.CorrelatedInputSet`
that shares the ego state set's generators through the features that are affine in the ego
state (CROWN's linear bounds, composed with the observation's affine rows), so a closed-loop
reach through the policy keeps the dependence on the state instead of re-boxing each period.

Checkpoints: ``save(path)`` writes ``path`` (the network's ``state_dict``, loaded back with
``weights_only=True``) and ``path.json`` (layer sizes, activations, observation).
"""

from __future__ import annotations

import json
import math
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from reach import CorrelatedInputSet, Interval, Zonotope
from reach.errors import InvalidInputError
from rta.constants import LANE_WIDTH_M
from rta.controllers.base import ActuatorLimits
from rta.world import WorldSet, WorldState

__all__ = ["Observation", "MLPPolicy", "FEATURES", "build_mlp"]

#: Features affine in the ego state (x, y, heading, speed): ``(row of the state, offset)``
#: before scaling; ``lane_offset_m`` is measured from the target lane's centre.
_AFFINE = {
    "ego_x_m": ((1.0, 0.0, 0.0, 0.0), 0.0),
    "ego_y_m": ((0.0, 1.0, 0.0, 0.0), 0.0),
    "ego_heading_rad": ((0.0, 0.0, 1.0, 0.0), 0.0),
    "ego_speed_mps": ((0.0, 0.0, 0.0, 1.0), 0.0),
    "lane_offset_m": ((0.0, 1.0, 0.0, 0.0), None),
}
#: Every feature: the affine ones, and the leader's (the nearest vehicle ahead in the ego's
#: lane, footprint gap capped at ``range_m``; relative speed ``v_ego - v_leader``, 0 when none
#: is within range).
FEATURES = (*_AFFINE, "lead_gap_m", "lead_rel_speed_mps")
_ACTS = ("relu", "tanh", "sigmoid", "leaky", "identity")


@dataclass(frozen=True)
class Observation:
    """A declared observation: ``features`` (names from :data:`FEATURES`), each divided by its
    ``scale``; ``target_lane`` for ``lane_offset_m``; ``range_m`` for the leader features."""

    features: tuple[str, ...] = (
        "ego_speed_mps",
        "lane_offset_m",
        "ego_heading_rad",
        "lead_gap_m",
        "lead_rel_speed_mps",
    )
    scale: tuple[float, ...] = (20.0, 4.0, 0.5, 60.0, 10.0)
    target_lane: int = 1
    range_m: float = 60.0
    lane_width_m: float = LANE_WIDTH_M

    def __post_init__(self) -> None:
        bad = [f for f in self.features if f not in FEATURES]
        if bad or not self.features:
            raise InvalidInputError(f"Observation: expected features among {list(FEATURES)}, got {list(self.features)}")
        if len(self.scale) != len(self.features) or not all(math.isfinite(s) and s > 0 for s in self.scale):
            raise InvalidInputError(f"Observation: expected one positive scale per feature, got {list(self.scale)}")
        if not self.range_m > 0:
            raise InvalidInputError(f"Observation: expected range_m > 0, got {self.range_m}")

    @property
    def size(self) -> int:
        return len(self.features)

    def _lane(self, y: float) -> int:
        return int(round(y / self.lane_width_m))

    def _offset(self, name: str) -> float:
        row, off = _AFFINE[name]
        return -self.target_lane * self.lane_width_m if off is None else off

    def observe(self, world: WorldState) -> np.ndarray:
        e = world.ego
        s = np.array([e.x_m, e.y_m, e.heading_rad, e.speed_mps])
        gap, rel = self.range_m, 0.0
        lane = self._lane(e.y_m)
        for o in world.others:
            g = o.x_m - e.x_m - 0.5 * (o.length_m + e.length_m)
            if o.x_m > e.x_m and self._lane(o.y_m) == lane and g < gap:
                gap, rel = max(g, 0.0), e.speed_mps - o.speed_mps
        vals = []
        for f in self.features:
            if f in _AFFINE:
                vals.append(float(np.dot(_AFFINE[f][0], s)) + self._offset(f))
            else:
                vals.append(gap if f == "lead_gap_m" else rel)
        return np.asarray(vals) / np.asarray(self.scale)

    def affine(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(M, m, mask)``: the rows ``obs = M s + m`` of the features affine in the ego state
        (``mask`` true there; zero rows elsewhere)."""
        M = np.zeros((self.size, 4))
        m = np.zeros(self.size)
        mask = np.zeros(self.size, dtype=bool)
        for i, f in enumerate(self.features):
            if f in _AFFINE:
                M[i] = np.asarray(_AFFINE[f][0]) / self.scale[i]
                m[i] = self._offset(f) / self.scale[i]
                mask[i] = True
        return M, m, mask

    def bounds(self, ws: WorldSet) -> tuple[np.ndarray, np.ndarray]:
        """A box over ``observe(w)`` for every world state ``w`` of ``ws`` (boxes: the ego's
        state set, one box per other vehicle). The leader is whichever vehicle may be the
        nearest one ahead in a lane the ego may be in."""
        if not isinstance(ws, WorldSet):
            raise InvalidInputError(f"Observation.bounds: expected a WorldSet, got {type(ws).__name__}")
        e = ws.ego_set
        elo, ehi = np.asarray(e.lower, dtype=float), np.asarray(e.upper, dtype=float)
        M, m, mask = self.affine()
        Mp, Mn = np.maximum(M, 0.0), np.minimum(M, 0.0)
        lo, hi = Mp @ elo + Mn @ ehi + m, Mp @ ehi + Mn @ elo + m
        ego = ws.nominal.ego
        ego_lanes = set(range(self._lane(elo[1]), self._lane(ehi[1]) + 1))
        g_lo, g_hi, r_lo, r_hi = self.range_m, self.range_m, math.inf, -math.inf
        none_possible = True
        for o, b in zip(ws.nominal.others, ws.other_sets, strict=True):
            blo, bhi = np.asarray(b.lower, dtype=float), np.asarray(b.upper, dtype=float)
            half = 0.5 * (o.length_m + ego.length_m)
            lanes = set(range(self._lane(blo[1]), self._lane(bhi[1]) + 1))
            maybe = bool(lanes & ego_lanes) and bhi[0] > elo[0]
            if not maybe:
                continue
            gl = max(blo[0] - ehi[0] - half, 0.0)
            gh = bhi[0] - elo[0] - half
            if gl >= self.range_m:
                continue  # never within range: it leaves the features at their no-leader values
            g_lo = min(g_lo, gl)
            r_lo, r_hi = min(r_lo, elo[3] - bhi[3]), max(r_hi, ehi[3] - blo[3])
            certain = len(lanes) == 1 and lanes == ego_lanes and blo[0] > ehi[0]
            if certain:
                g_hi = min(g_hi, max(gh, 0.0))
                if gh < self.range_m:
                    none_possible = False
        if none_possible:
            r_lo, r_hi = min(r_lo, 0.0), max(r_hi, 0.0)
        for i, f in enumerate(self.features):
            if f == "lead_gap_m":
                lo[i], hi[i] = g_lo / self.scale[i], max(g_hi, g_lo) / self.scale[i]
            elif f == "lead_rel_speed_mps":
                lo[i], hi[i] = r_lo / self.scale[i], r_hi / self.scale[i]
        return lo, hi


def build_mlp(sizes: list[int], activation: str = "tanh") -> Any:
    """A ``torch.nn.Sequential``: ``Linear`` layers of ``sizes`` with ``activation`` between them."""
    import torch.nn as nn

    acts = {
        "relu": nn.ReLU,
        "tanh": nn.Tanh,
        "sigmoid": nn.Sigmoid,
        "leaky": lambda: nn.LeakyReLU(0.1),
        "identity": nn.Identity,
    }
    if activation not in acts or len(sizes) < 2 or min(sizes) < 1:
        raise InvalidInputError(f"build_mlp: expected sizes (>= 2 of them, >= 1) and an activation among {list(acts)}, "
                                f"got {sizes}, {activation!r}")
    mods: list[Any] = []
    for i, (a, b) in enumerate(zip(sizes[:-1], sizes[1:], strict=True)):
        mods.append(nn.Linear(a, b))
        if i < len(sizes) - 2:
            mods.append(acts[activation]())
    return nn.Sequential(*mods)


@dataclass
class MLPPolicy:
    """A torch MLP over a declared :class:`Observation` (see the module docstring)."""

    network: Any
    observation: Observation = field(default_factory=Observation)
    limits: ActuatorLimits = field(default_factory=ActuatorLimits)
    method: str = "crown"
    name: str = "mlp"
    sizes: tuple[int, ...] = ()
    activation: str = ""

    def __post_init__(self) -> None:
        from rta.learning import crown

        if self.method not in crown.METHODS:
            raise InvalidInputError(f"MLPPolicy: expected method one of {list(crown.METHODS)}, got {self.method!r}")
        self._layers = crown.layers_of(self.network)
        first = next(layer for layer in self._layers if layer.kind == "linear")
        last = [layer for layer in self._layers if layer.kind == "linear"][-1]
        assert first.W is not None and last.W is not None
        if first.W.shape[1] != self.observation.size or last.W.shape[0] != 2:
            raise InvalidInputError(
                f"MLPPolicy: expected a network from {self.observation.size} observation features to 2 "
                f"actions, got {first.W.shape[1]} -> {last.W.shape[0]}"
            )

    # -- the controller protocol
    def normalized_action(self, world: WorldState) -> np.ndarray:
        import torch

        obs = torch.as_tensor(self.observation.observe(world), dtype=torch.float32)[None]
        with torch.no_grad():
            out = self.network(obs)[0].double().numpy()
        return np.clip(out, -1.0, 1.0)

    def command(self, world: WorldState) -> tuple[float, float]:
        return self.limits.from_action(self.normalized_action(world))

    def _to_command(self, lo: np.ndarray, hi: np.ndarray) -> Interval:
        a_lo, s_lo = self.limits.from_action(np.clip(lo, -1.0, 1.0))
        a_hi, s_hi = self.limits.from_action(np.clip(hi, -1.0, 1.0))
        return Interval([a_lo, s_lo], [a_hi, s_hi])

    def command_set(self, world_set: WorldSet) -> Interval:
        """A sound box over (accel_mps2, steering_rad) containing ``command(w)`` for every
        world state ``w`` of ``world_set``."""
        from rta.learning import crown

        lo, hi = self.observation.bounds(world_set)
        return self._to_command(*crown.bound(self._layers, lo, hi, self.method))

    def input_set(self, S: Zonotope, world_set: WorldSet) -> CorrelatedInputSet | Interval:
        """The command bound as a set sharing ``S``'s generators (see the module docstring);
        the plain box (:meth:`command_set`) when the network's output may be clipped over the
        set (the clip is not affine) or no feature is affine in the ego state."""
        from rta.learning import crown

        lo, hi = self.observation.bounds(world_set)
        M, m, mask = self.observation.affine()
        lb = crown.crown(self._layers, lo, hi)  # once: the box below and the linear bounds
        box = self._to_command(lb.lower, lb.upper) if self.method == "crown" else self.command_set(world_set)
        if not mask.any() or np.any(lb.lower < -1.0) or np.any(lb.upper > 1.0):
            return box
        A = 0.5 * (lb.A_l + lb.A_u)  # the midline of CROWN's two linear bounds
        c = 0.5 * (lb.c_l + lb.c_u)
        gap = _concretize_max(lb.A_u - lb.A_l, lb.c_u - lb.c_l, lo, hi)  # upper - lower over the box, >= 0
        # out in A o + c +- gap/2; o = M s + m on the affine rows, its box elsewhere
        Aa, Af = A[:, mask], A[:, ~mask]
        fc, fr = 0.5 * (lo[~mask] + hi[~mask]), 0.5 * (hi[~mask] - lo[~mask])
        G = np.asarray(S.generators, dtype=float)
        centre = Aa @ (M[mask] @ np.asarray(S.center, dtype=float) + m[mask]) + Af @ fc + c
        shared = Aa @ M[mask] @ G
        own = np.abs(Af) @ fr + 0.5 * np.maximum(gap, 0.0)
        own = own + crown.PAD * (1.0 + np.abs(centre) + np.abs(shared).sum(axis=1))  # float32 evaluation
        # the action map is affine per axis: accel = a0 + a1 out_0, steering = s1 out_1
        lim = self.limits
        scale = np.array([(lim.accel_max_mps2 - lim.accel_min_mps2) / 2.0, lim.steering_max_rad])
        shift = np.array([lim.accel_min_mps2 + scale[0], 0.0])
        Z = Zonotope(scale * centre + shift, np.hstack([scale[:, None] * shared, np.diag(scale * own)]))
        return CorrelatedInputSet(Z, G.shape[1])

    # -- checkpoints
    def save(self, path: str | Path) -> Path:
        import torch

        p = Path(path)
        p.parent.mkdir(parents=True, exist_ok=True)
        torch.save(self.network.state_dict(), p)
        meta = {
            "kind": "mlp-policy",
            "sizes": list(self.sizes),
            "activation": self.activation,
            "observation": {k: (list(v) if isinstance(v, tuple) else v) for k, v in asdict(self.observation).items()},
            "method": self.method,
            "name": self.name,
        }
        p.with_suffix(p.suffix + ".json").write_text(json.dumps(meta, indent=1) + "\n")
        return p

    @classmethod
    def create(
        cls, sizes: list[int], activation: str = "tanh", observation: Observation | None = None, **kw: Any
    ) -> MLPPolicy:
        obs = observation or Observation()
        return cls(build_mlp(sizes, activation), obs, sizes=tuple(sizes), activation=activation, **kw)

    @classmethod
    def load(cls, path: str | Path, method: str | None = None) -> MLPPolicy:
        """From ``save``'s two files (the weights read with ``weights_only=True``)."""
        from rta.learning.weights import load_state_dict

        p = Path(path)
        meta_p = p.with_suffix(p.suffix + ".json")
        if not meta_p.exists():
            raise InvalidInputError(f"MLPPolicy.load: expected {str(meta_p)!r} beside the weights (sizes, activation, "
                                    "observation), got none")
        try:
            meta = json.loads(meta_p.read_text())
            sizes, act = [int(x) for x in meta["sizes"]], str(meta["activation"])
            od = dict(meta["observation"])
            obs = Observation(
                tuple(od["features"]),
                tuple(float(x) for x in od["scale"]),
                int(od.get("target_lane", 1)),
                float(od.get("range_m", 60.0)),
                float(od.get("lane_width_m", LANE_WIDTH_M)),
            )
        except (KeyError, TypeError, ValueError, json.JSONDecodeError) as exc:
            raise InvalidInputError(f"MLPPolicy.load: {str(meta_p)!r} is not an MLP policy description: "
                                    f"{type(exc).__name__}: {exc}") from None
        state, _ = load_state_dict(p, "MLPPolicy.load")
        net = build_mlp(sizes, act)
        try:
            net.load_state_dict(state)
        except RuntimeError as exc:
            raise InvalidInputError(f"MLPPolicy.load: the weights do not fit sizes {sizes}: {exc}") from None
        ctrl = cls(net, obs, method=method or str(meta.get("method", "crown")), name=str(meta.get("name", "mlp")),
                   sizes=tuple(sizes), activation=act)
        ctrl.weights_path = p  # type: ignore[attr-defined]
        return ctrl


def _concretize_max(A: np.ndarray, c: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    xc, xr = 0.5 * (lo + hi), 0.5 * (hi - lo)
    return A @ xc + c + np.abs(A) @ xr
