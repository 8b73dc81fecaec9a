"""The attention PPO's bound with zonotopes (DeepZ) through the MLPs and interval attention in
between (``command_bounds(..., "deepz")``): the ego embedding and the actor's layers keep their
dependence on the observation; the attention scores are computed on the zonotopes too."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from rta.learning.bounds_ibp import _F32, Box, _attention_output, _finite_action_box, attention_bounds
from rta.learning.crown import Layer, deepz_relu, layers_of, propagate

__all__ = ["policy_action_bounds_deepz", "attention_bounds_zonotope"]


class _Z:
    """A zonotope ``c + G e`` over shared noise symbols (rows = neurons)."""

    __slots__ = ("c", "G")

    def __init__(self, c: np.ndarray, G: np.ndarray) -> None:
        self.c = c
        self.G = G

    def bounds(self) -> Box:
        r = np.abs(self.G).sum(axis=1)
        return self.c - r, self.c + r


def _z_linear(layer: Layer, z: _Z) -> _Z:
    W, b = layer.W, layer.b
    assert W is not None and b is not None
    c = W @ z.c + b
    G = W @ z.G
    pad = _F32 * (1.0 + np.abs(c) + np.abs(G).sum(axis=1))
    return _Z(c, np.hstack([G, np.diag(pad)]))


def _z_relu(layer: Layer, z: _Z) -> _Z:
    if layer.kind != "relu":
        raise TypeError(f"bounds: unsupported layer {layer.kind!r}")
    c, G, cross, mu = deepz_relu(z.c, z.G)
    new = np.zeros((len(c), int(cross.sum())))
    new[np.nonzero(cross)[0], np.arange(int(cross.sum()))] = mu[cross]
    return _Z(c, np.hstack([G, new]))


def _z_mlp(seq: Any, z: _Z) -> _Z:
    return propagate(layers_of(seq), z, _z_linear, _z_relu)


def policy_action_bounds_deepz(policy: Any, obs_lo: np.ndarray, obs_hi: np.ndarray, maybe: np.ndarray) -> Box:
    """Like :func:`policy_action_bounds`, with zonotopes through the MLPs (DeepZ ReLUs) so that
    the ego embedding and the actor's layers keep their dependence on the observation."""
    rows, F = obs_lo.shape
    c0 = 0.5 * (obs_lo + obs_hi)
    r0 = 0.5 * (obs_hi - obs_lo)
    idx = np.nonzero(r0.ravel() > 0)[0]
    P = len(idx)

    def row_z(k: int) -> _Z:
        G = np.zeros((F, P))
        for col, flat in enumerate(idx):
            rr, ff = divmod(int(flat), F)
            if rr == k:
                G[ff, col] = r0[rr, ff]
        return _Z(c0[k].copy(), G)

    fx = policy.features_extractor
    ez = _z_mlp(fx.ego_mlp, row_z(0))
    e_lo, e_hi = ez.bounds()
    ozs = [_z_mlp(fx.others_mlp, row_z(k)) for k in range(1, rows)]
    if rows > 1:
        kv_lo = np.vstack([e_lo] + [z.bounds()[0] for z in ozs])
        kv_hi = np.vstack([e_hi] + [z.bounds()[1] for z in ozs])
    else:
        kv_lo, kv_hi = e_lo[None], e_hi[None]
    i_lo, i_hi = attention_bounds(fx.attention, e_lo, e_hi, kv_lo, kv_hi, maybe)
    z_lo, z_hi = attention_bounds_zonotope(fx.attention, [ez, *ozs], P, maybe)
    a_lo, a_hi = np.maximum(i_lo, z_lo), np.minimum(i_hi, z_hi)  # both sound
    # features: the ego embedding keeps its generators; the attention output is a box
    n_att = len(a_lo)
    G = np.zeros((len(ez.c) + n_att, ez.G.shape[1] + n_att))
    G[: len(ez.c), : ez.G.shape[1]] = ez.G
    G[len(ez.c) :, ez.G.shape[1] :] = np.diag(0.5 * (a_hi - a_lo))
    fz = _Z(np.concatenate([ez.c, 0.5 * (a_lo + a_hi)]), G)
    pz = _z_mlp(policy.mlp_extractor.policy_net, fz)
    lin = layers_of(policy.action_net)[0]
    az = _z_linear(lin, pz)
    lo, hi = az.bounds()
    return _finite_action_box(np.tanh(lo), np.tanh(hi))


def _common(zs: list[_Z], P: int) -> list[_Z]:
    """Put zonotopes that share the first ``P`` noise symbols (the observation's) and own the
    rest (their ReLU relaxations) into one generator space."""
    widths = [z.G.shape[1] - P for z in zs]
    W = P + sum(widths)
    out, off = [], P
    for z, w in zip(zs, widths, strict=True):
        G = np.zeros((z.G.shape[0], W))
        G[:, :P] = z.G[:, :P]
        G[:, off : off + w] = z.G[:, P:]
        off += w
        out.append(_Z(z.c, G))
    return out


def attention_bounds_zonotope(att: Any, zs: list[_Z], P: int, maybe: np.ndarray) -> Box:
    """Attention bounds with the scores computed on zonotopes: ``q.k`` is its first-order part
    over the shared noise symbols plus the interval of ``dq.dk`` (``sum_j r_q_j r_k_j``), so the
    dependence of the query and the keys on the same observation is kept. Weights and output as
    in :func:`attention_bounds`. Sound."""
    E = att.embed_dim
    H = att.num_heads
    dh = E // H
    W_in = att.in_proj_weight.detach().double().numpy()
    b_in = att.in_proj_bias.detach().double().numpy()
    cz = _common(zs, P)
    q_c = W_in[:E] @ cz[0].c + b_in[:E]
    q_G = W_in[:E] @ cz[0].G
    k_c = np.array([W_in[E : 2 * E] @ z.c + b_in[E : 2 * E] for z in cz])
    k_G = np.array([W_in[E : 2 * E] @ z.G for z in cz])  # (m, E, W)
    v_lo, v_hi = [], []
    for z in cz:
        c = W_in[2 * E :] @ z.c + b_in[2 * E :]
        r = np.abs(W_in[2 * E :] @ z.G).sum(axis=1)
        pad = _F32 * (1.0 + np.abs(c) + r)
        v_lo.append(c - r - pad)
        v_hi.append(c + r + pad)
    V_lo, V_hi = np.array(v_lo), np.array(v_hi)
    scale = 1.0 / math.sqrt(dh)
    scores: list[Box] = []
    for h in range(H):
        sl = slice(h * dh, (h + 1) * dh)
        qc, qG = q_c[sl], q_G[sl]
        rq = np.abs(qG).sum(axis=1)
        s_lo, s_hi = np.empty(len(cz)), np.empty(len(cz))
        for i in range(len(cz)):
            kc, kG = k_c[i, sl], k_G[i, sl]
            rk = np.abs(kG).sum(axis=1)
            centre = float(qc @ kc)
            lin = qc @ kG + kc @ qG  # (W,)
            rad = float(np.abs(lin).sum() + rq @ rk)
            rad += _F32 * (1.0 + abs(centre) + rad)
            s_lo[i], s_hi[i] = (centre - rad) * scale, (centre + rad) * scale
        scores.append((s_lo, s_hi))
    return _attention_output(att, scores, V_lo, V_hi, maybe)

