"""Sound output bounds of a small feed-forward torch network over an input box.

Networks: a ``torch.nn.Sequential`` (nested ones are flattened) of ``Linear``, ``ReLU``,
``LeakyReLU``, ``Tanh``, ``Sigmoid``, ``Identity`` and ``Hardtanh`` (the last as a clip), the
layers of a small control policy. Three tiers, cheapest first:

* **IBP** (interval bound propagation): ``Linear`` in centre-radius form, activations monotone;
* **DeepZ** (zonotopes): ``Linear`` exact, each activation replaced by an affine function of its
  input plus a fresh error term (the relaxation below), so that correlations between neurons
  survive;
* **CROWN** (backward linear relaxation): every output, and every hidden pre-activation in
  turn, is bounded by a linear function of the *input*, obtained by propagating linear bounds
  backward through the relaxed activations; the result is a pair of affine functions
  ``A_l x + c_l <= f(x) <= A_u x + c_u`` valid on the whole box (:class:`LinearBound`), whose
  extremes over the box are the interval bound.

Activation relaxations, per neuron with pre-activation bounds ``[l, u]``:

* ``ReLU`` / ``LeakyReLU(s)`` (``s < 1``): exact when ``[l, u]`` is on one side of 0; otherwise
  the chord from ``(l, f(l))`` to ``(u, f(u))`` above, and ``a x`` below with ``a = 1`` when
  ``u > -l`` else ``s`` (CROWN's adaptive lower line);
* ``Tanh`` / ``Sigmoid`` (and any smooth monotone activation given its derivative's extrema):
  two lines with the chord's slope ``k``; their offsets are the exact extremes of
  ``f(x) - k x`` over ``[l, u]`` — at the ends and at the stationary points where ``f'(x) = k``
  (closed forms for both), so the band contains the function;
* ``Hardtanh(a, b)``: ``clip`` relaxed like a pair of ReLUs (exact where the interval is on one
  piece, the chord and the adaptive lines otherwise).

Rounding: torch evaluates in float32 while the bounds are computed in float64; every bound is
padded by a relative margin (``PAD``) that covers float32 dot products of a few hundred terms.
Soundness is tested against dense sampling (corners and uniform points) on networks and boxes
drawn by hypothesis, and against auto_LiRPA where it is installed (``benchmarks/``).
"""

from __future__ import annotations

import weakref
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, TypeVar

import numpy as np

from reach.errors import InvalidInputError

__all__ = [
    "Layer",
    "layers_of",
    "propagate",
    "relu_chord",
    "deepz_relu",
    "ibp",
    "deepz",
    "crown",
    "LinearBound",
    "bound",
    "METHODS",
    "state_feedback_input",
]

METHODS = ("ibp", "deepz", "crown")
PAD = 1e-5  # relative margin for float32 evaluation (eps32 = 1.2e-7, a few hundred terms)
T = TypeVar("T")


@dataclass(frozen=True)
class Layer:
    """One layer: ``kind`` in ``linear``, ``relu``, ``leaky``, ``tanh``, ``sigmoid``,
    ``identity``, ``clip``; ``W``, ``b`` for ``linear``; ``slope`` for ``leaky``; ``lo``,
    ``hi`` for ``clip``."""

    kind: str
    W: np.ndarray | None = None
    b: np.ndarray | None = None
    slope: float = 0.0
    lo: float = -1.0
    hi: float = 1.0


_LAYERS: weakref.WeakKeyDictionary[Any, tuple[tuple[Any, ...], list[Layer]]] = weakref.WeakKeyDictionary()


def _weights_key(module: Any) -> tuple[Any, ...]:
    """Each parameter's identity, storage and in-place version (an optimizer step bumps it)."""
    return tuple((id(p), p.data_ptr(), p._version, tuple(p.shape)) for p in module.parameters())


def layers_of(module: Any) -> list[Layer]:
    """The layers of a torch module (``Sequential``, possibly nested), as float64 arrays (read
    once per module and weights: kept while its parameters are unchanged, read-only). A layer of
    another kind is an :class:`InvalidInputError` naming it."""
    try:
        key = _weights_key(module)
        hit = _LAYERS.get(module)
    except (TypeError, AttributeError):  # not weak-referenceable (or not a torch module): read every time
        return _read_layers(module)
    if hit is not None and hit[0] == key:
        return list(hit[1])
    out = _read_layers(module)
    for a in [x for layer in out for x in (layer.W, layer.b) if x is not None]:
        a.setflags(write=False)
    _LAYERS[module] = (key, out)
    return list(out)


def _read_layers(module: Any) -> list[Layer]:
    import torch.nn as nn

    out: list[Layer] = []

    def visit(m: Any) -> None:
        if isinstance(m, nn.Sequential):
            for c in m:
                visit(c)
        elif isinstance(m, nn.Linear):
            b = m.bias.detach().double().numpy() if m.bias is not None else np.zeros(m.out_features)
            out.append(Layer("linear", m.weight.detach().double().numpy().copy(), b.copy()))
        elif isinstance(m, nn.ReLU):
            out.append(Layer("relu"))
        elif isinstance(m, nn.LeakyReLU):
            if not 0.0 <= m.negative_slope < 1.0:
                raise InvalidInputError(f"layers_of: expected a LeakyReLU slope in [0, 1), got {m.negative_slope}")
            out.append(Layer("leaky", slope=float(m.negative_slope)))
        elif isinstance(m, nn.Tanh):
            out.append(Layer("tanh"))
        elif isinstance(m, nn.Sigmoid):
            out.append(Layer("sigmoid"))
        elif isinstance(m, nn.Identity):
            out.append(Layer("identity"))
        elif isinstance(m, nn.Hardtanh):
            out.append(Layer("clip", lo=float(m.min_val), hi=float(m.max_val)))
        else:
            raise InvalidInputError(f"layers_of: expected Linear, ReLU, LeakyReLU, Tanh, Sigmoid, Identity or Hardtanh "
                                    f"layers (in a Sequential), got {type(m).__name__}")

    visit(module)
    if not any(layer.kind == "linear" for layer in out):
        raise InvalidInputError("layers_of: expected at least one Linear layer")
    return out


def propagate(layers: list[Layer], state: T, linear: Callable[[Layer, T], T], activation: Callable[[Layer, T], T]) -> T:
    """The one walk through a network: ``state`` through every layer in turn, ``linear`` for a
    ``linear`` layer, ``activation`` for any other. Every tier (IBP, DeepZ, and the attention
    PPO's bounds in :mod:`rta.learning.bounds`) is a pair of such steps."""
    for layer in layers:
        state = linear(layer, state) if layer.kind == "linear" else activation(layer, state)
    return state


def _pad(lo: np.ndarray, hi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    m = PAD * (1.0 + np.maximum(np.abs(lo), np.abs(hi)))
    return lo - m, hi + m


# ------------------------------------------------------------------ activation relaxations
def _f(kind: str, x: np.ndarray, layer: Layer) -> np.ndarray:
    if kind == "relu":
        return np.maximum(x, 0.0)
    if kind == "leaky":
        return np.where(x >= 0, x, layer.slope * x)
    if kind == "tanh":
        return np.tanh(x)
    if kind == "sigmoid":
        return 0.5 * (1.0 + np.tanh(0.5 * x))
    if kind == "clip":
        return np.clip(x, layer.lo, layer.hi)
    return x


def _stationary(kind: str, k: np.ndarray) -> list[np.ndarray]:
    """The points where ``f'(x) = k`` (nan where none)."""
    with np.errstate(invalid="ignore", divide="ignore"):
        if kind == "tanh":  # 1 - tanh^2 = k
            t = np.sqrt(np.clip(1.0 - k, 0.0, 1.0))
            x = np.arctanh(np.where(t < 1.0, t, np.nan))
            return [x, -x]
        # sigmoid: s (1 - s) = k
        d = np.sqrt(np.clip(1.0 - 4.0 * k, 0.0, 1.0))
        out = []
        for s in (0.5 * (1.0 + d), 0.5 * (1.0 - d)):
            ok = (s > 0.0) & (s < 1.0)
            out.append(np.where(ok, np.log(np.where(ok, s, 0.5) / np.where(ok, 1.0 - s, 0.5)), np.nan))
        return out


def relu_chord(l: np.ndarray, u: np.ndarray, slope: float = 0.0) -> np.ndarray:
    """The slope of the chord of a ReLU (``LeakyReLU(slope)``) from ``(l, f(l))`` to ``(u, f(u))``
    for ``l < 0 < u``: the upper line of every ReLU relaxation here (CROWN's and DeepZ's)."""
    return (u - slope * l) / (u - l)


def deepz_relu(c: np.ndarray, G: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """DeepZ's ReLU relaxation of the affine form ``c + G e`` (rows = neurons, ``e`` in
    [-1, 1]): ``(c', G', cross, mu)``. Over the form's bounds ``[lo, hi]`` a dead neuron
    (``hi <= 0``) becomes 0; a straddling one (``lo < 0 < hi``) becomes ``lam x + mu`` (``lam``
    the chord's slope, ``mu = -lam lo / 2``: the middle of the band between the chord and its
    parallel through 0) and needs a fresh error term of radius ``mu``, which the caller
    appends (``cross`` marks those rows); any other is exact. New arrays; the input is not
    modified."""
    r = np.abs(G).sum(axis=1)
    lo, hi = c - r, c + r
    c = c.copy()
    G = G.copy()
    dead = hi <= 0
    c[dead] = 0.0
    G[dead] = 0.0
    cross = (lo < 0) & (hi > 0)
    lam = np.where(cross, relu_chord(np.where(cross, lo, -1.0), np.where(cross, hi, 1.0)), 0.0)
    mu = -lam * lo / 2.0
    c[cross] = lam[cross] * c[cross] + mu[cross]
    G[cross] = lam[cross, None] * G[cross]
    return c, G, cross, mu


def relax(layer: Layer, l: np.ndarray, u: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Per-neuron lines ``al x + bl <= f(x) <= au x + bu`` on ``[l, u]`` (see the module
    docstring)."""
    kind = layer.kind
    n = l.shape[0]
    if kind in ("identity",):
        return np.ones(n), np.zeros(n), np.ones(n), np.zeros(n)
    if kind in ("relu", "leaky"):
        s = 0.0 if kind == "relu" else layer.slope
        al, bl, au, bu = np.ones(n), np.zeros(n), np.ones(n), np.zeros(n)
        neg = u <= 0.0
        al[neg] = au[neg] = s
        mid = (l < 0.0) & (u > 0.0)
        if mid.any():
            lm, um = l[mid], u[mid]
            k = relu_chord(lm, um, s)
            au[mid] = k
            bu[mid] = um - k * um
            al[mid] = np.where(um > -lm, 1.0, s)
        return al, bl, au, bu
    if kind == "clip":
        # clip = lo + relu(x - lo) - relu(x - hi): exact on one piece, else the chord and
        # tangent-free lines of slope 0 or 1, sound by the piecewise-linear shape
        fl, fu = _f("clip", l, layer), _f("clip", u, layer)
        w = np.maximum(u - l, 1e-300)
        k = (fu - fl) / w
        al, au = k.copy(), k.copy()
        # offsets: extremes of f(x) - k x at the ends and the two kinks inside [l, u]
        cand = [l, u, np.clip(np.full(n, layer.lo), l, u), np.clip(np.full(n, layer.hi), l, u)]
        vals = np.stack([_f("clip", c, layer) - k * c for c in cand])
        return al, vals.min(axis=0), au, vals.max(axis=0)
    if kind in ("tanh", "sigmoid"):
        fl, fu = _f(kind, l, layer), _f(kind, u, layer)
        w = u - l
        tiny = w < 1e-9
        with np.errstate(invalid="ignore", divide="ignore"):
            k = np.where(tiny, 0.0, (fu - fl) / np.where(tiny, 1.0, w))
        if tiny.any():  # a point: the derivative at it, the band covers the rounding
            c = 0.5 * (l + u)
            fc = _f(kind, c, layer)
            k = np.where(tiny, (1.0 - fc**2) if kind == "tanh" else fc * (1.0 - fc), k)
        cand = [l, u] + [np.where((x >= l) & (x <= u), x, l) for x in _stationary(kind, k)]
        vals = np.stack([_f(kind, c, layer) - k * c for c in cand])
        bl, bu = vals.min(axis=0), vals.max(axis=0)
        m = 1e-12 * (1.0 + np.abs(k) * np.maximum(np.abs(l), np.abs(u)))
        return k, bl - m, k, bu + m
    raise InvalidInputError(f"relax: unknown layer kind {kind!r}")


# ------------------------------------------------------------------ IBP and DeepZ
def _check_box(layers: list[Layer], lower: Any, upper: Any) -> tuple[np.ndarray, np.ndarray]:
    lo = np.asarray(lower, dtype=float).reshape(-1)
    hi = np.asarray(upper, dtype=float).reshape(-1)
    first = next(layer for layer in layers if layer.kind == "linear")
    assert first.W is not None
    if lo.shape != hi.shape or lo.shape[0] != first.W.shape[1]:
        raise InvalidInputError(
            f"bound: expected input bounds of length {first.W.shape[1]}, got {lo.shape} and {hi.shape}"
        )
    if not (np.all(np.isfinite(lo)) and np.all(np.isfinite(hi)) and np.all(lo <= hi)):
        raise InvalidInputError("bound: expected finite input bounds with lower <= upper")
    return lo, hi


def ibp(layers: list[Layer], lower: Any, upper: Any) -> tuple[np.ndarray, np.ndarray]:
    """Interval bound propagation: ``(lower, upper)`` of the output over the box."""
    return propagate(layers, _check_box(layers, lower, upper), _ibp_linear, ibp_activation)


def _ibp_linear(layer: Layer, box: tuple[np.ndarray, np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    assert layer.W is not None and layer.b is not None
    lo, hi = box
    c, r = 0.5 * (lo + hi), 0.5 * (hi - lo)
    c, r = layer.W @ c + layer.b, np.abs(layer.W) @ r
    return _pad(c - r, c + r)


def ibp_activation(layer: Layer, box: tuple[np.ndarray, np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    """An activation over a box: every supported activation is monotone non-decreasing."""
    return _f(layer.kind, box[0], layer), _f(layer.kind, box[1], layer)


def deepz(layers: list[Layer], lower: Any, upper: Any) -> tuple[np.ndarray, np.ndarray]:
    """Zonotope propagation: ``(lower, upper)`` of the output over the box."""
    lo, hi = _check_box(layers, lower, upper)
    c, G = propagate(layers, (0.5 * (lo + hi), np.diag(0.5 * (hi - lo))), _deepz_linear, _deepz_activation)
    r = np.abs(G).sum(axis=1)
    return _pad(c - r, c + r)


def _deepz_linear(layer: Layer, z: tuple[np.ndarray, np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    assert layer.W is not None and layer.b is not None
    c, G = layer.W @ z[0] + layer.b, layer.W @ z[1]
    r = np.abs(G).sum(axis=1)
    m = PAD * (1.0 + np.abs(c) + r)
    return c, np.hstack([G, np.diag(m)])


def _deepz_activation(layer: Layer, z: tuple[np.ndarray, np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    c, G = z
    r = np.abs(G).sum(axis=1)
    al, bl, au, bu = relax(layer, c - r, c + r)
    # f(x) in [al x + bl, au x + bu]; with al == au (every relaxation but ReLU's straddling
    # lower line) that is k x + mid +- half; else the midline of the two lines, whose gap over
    # [l, u] is the new error term
    k = 0.5 * (al + au)
    lo_x, hi_x = c - r, c + r
    gap_hi = np.maximum((au - k) * lo_x + bu, (au - k) * hi_x + bu)  # upper line - k x, its max
    gap_lo = np.minimum((al - k) * lo_x + bl, (al - k) * hi_x + bl)  # lower line - k x, its min
    mid, half = 0.5 * (gap_hi + gap_lo), 0.5 * (gap_hi - gap_lo)
    return k * c + mid, np.hstack([k[:, None] * G, np.diag(half)])


# ------------------------------------------------------------------ CROWN
@dataclass(frozen=True)
class LinearBound:
    """``A_l x + c_l <= f(x) <= A_u x + c_u`` for every ``x`` in ``[x_lo, x_hi]``; ``lower``
    and ``upper`` are those functions' extremes over the box (the interval bound)."""

    A_l: np.ndarray
    c_l: np.ndarray
    A_u: np.ndarray
    c_u: np.ndarray
    x_lo: np.ndarray
    x_hi: np.ndarray
    lower: np.ndarray
    upper: np.ndarray


def _concretize(A: np.ndarray, c: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    xc, xr = 0.5 * (lo + hi), 0.5 * (hi - lo)
    mid = A @ xc + c
    rad = np.abs(A) @ xr
    return mid - rad, mid + rad


def _backward(layers: list[Layer], upto: int, relaxations: dict[int, tuple[np.ndarray, ...]],
              n_in: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Linear bounds in the input of the output of ``layers[:upto]`` (``upto``: index after a
    linear layer), using the relaxations of the activations before it."""
    last = layers[upto - 1]
    assert last.kind == "linear" and last.W is not None and last.b is not None
    Lu, cu = last.W.copy(), last.b.copy()
    Ll, cl = last.W.copy(), last.b.copy()
    for i in range(upto - 2, -1, -1):
        layer = layers[i]
        if layer.kind == "linear":
            assert layer.W is not None and layer.b is not None
            cu, cl = cu + Lu @ layer.b, cl + Ll @ layer.b
            Lu, Ll = Lu @ layer.W, Ll @ layer.W
        else:
            al, bl, au, bu = relaxations[i]
            Pu, Nu = np.maximum(Lu, 0.0), np.minimum(Lu, 0.0)
            Pl, Nl = np.maximum(Ll, 0.0), np.minimum(Ll, 0.0)
            cu = cu + Pu @ bu + Nu @ bl
            cl = cl + Pl @ bl + Nl @ bu
            Lu = Pu * au + Nu * al
            Ll = Pl * al + Nl * au
    assert Lu.shape[1] == n_in
    return Ll, cl, Lu, cu


def crown(layers: list[Layer], lower: Any, upper: Any) -> LinearBound:
    """CROWN: linear bounds of the output in the input over the box (see the module
    docstring); intermediate pre-activation bounds by CROWN too (one backward pass per
    layer)."""
    lo, hi = _check_box(layers, lower, upper)
    n_in = lo.shape[0]
    relaxations: dict[int, tuple[np.ndarray, ...]] = {}
    pre: tuple[np.ndarray, np.ndarray] | None = None
    pending: list[int] = []  # activation indices after the last linear layer, applied in turn
    out_l = out_u = None
    for i, layer in enumerate(layers):
        if layer.kind == "linear":
            Ll, cl, Lu, cu = _backward(layers, i + 1, relaxations, n_in)
            a, _ = _concretize(Ll, cl, lo, hi)
            _, b = _concretize(Lu, cu, lo, hi)
            pre = _pad(a, b)
            out_l, out_u = (Ll, cl), (Lu, cu)
            pending = []
        else:
            if pre is None:
                raise InvalidInputError("crown: expected a Linear layer first")
            relaxations[i] = relax(layer, *pre)
            pending.append(i)
            pre = (_f(layer.kind, pre[0], layer), _f(layer.kind, pre[1], layer))  # monotone: for a following activation
    assert out_l is not None and out_u is not None and pre is not None
    Ll, cl = out_l
    Lu, cu = out_u
    if pending:  # the network ends in activations: push the linear bounds through them
        for i in pending:
            al, bl, au, bu = relaxations[i]
            # f(z) <= au z + bu <= au (Lu x + cu) + bu when au >= 0 (monotone activations)
            Lu, cu = au[:, None] * Lu, au * cu + bu
            Ll, cl = al[:, None] * Ll, al * cl + bl
    a, _ = _concretize(Ll, cl, lo, hi)
    _, b = _concretize(Lu, cu, lo, hi)
    a, b = _pad(a, b)
    if pending:  # the interval of the final activations is also a bound: keep the tighter
        a, b = np.maximum(a, pre[0] - PAD * (1 + np.abs(pre[0]))), np.minimum(b, pre[1] + PAD * (1 + np.abs(pre[1])))
    return LinearBound(Ll, cl, Lu, cu, lo, hi, a, b)


def bound(module_or_layers: Any, lower: Any, upper: Any, method: str = "crown") -> tuple[np.ndarray, np.ndarray]:
    """``(lower, upper)`` of the network's output over the input box by ``method`` (one of
    :data:`METHODS`)."""
    layers = module_or_layers if isinstance(module_or_layers, list) else layers_of(module_or_layers)
    if method == "ibp":
        return ibp(layers, lower, upper)
    if method == "deepz":
        return deepz(layers, lower, upper)
    if method == "crown":
        r = crown(layers, lower, upper)
        return r.lower, r.upper
    raise InvalidInputError(f"bound: expected method one of {list(METHODS)}, got {method!r}")


def state_feedback_input(layers: list[Layer], S: Any) -> Any:
    """For a network ``u = f(s)`` of the state itself: a :class:`reach.CorrelatedInputSet`
    containing ``f(s)`` for every ``s`` of the zonotope ``S``, sharing ``S``'s generators (the
    midline of CROWN's two linear bounds over ``S``'s box applied to ``S``; their gap, and the
    float32 margin, as the input's own term) — the input of one period of a closed-loop
    ``reach_bicycle`` through the network."""
    from reach import CorrelatedInputSet, Zonotope

    h = S.interval_hull()
    lo, hi = np.asarray(h.lower, dtype=float), np.asarray(h.upper, dtype=float)
    lb = crown(layers, lo, hi)
    A, c = 0.5 * (lb.A_l + lb.A_u), 0.5 * (lb.c_l + lb.c_u)
    gap = _concretize(lb.A_u - lb.A_l, lb.c_u - lb.c_l, lo, hi)[1]  # upper - lower, its max over the box
    G = np.asarray(S.generators, dtype=float)
    centre = A @ np.asarray(S.center, dtype=float) + c
    shared = A @ G
    own = 0.5 * np.maximum(gap, 0.0) + PAD * (1.0 + np.abs(centre) + np.abs(shared).sum(axis=1))
    return CorrelatedInputSet(Zonotope(centre, np.hstack([shared, np.diag(own)])), G.shape[1])
