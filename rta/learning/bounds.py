"""A sound set-valued bound of the attention PPO's command over a set of world states.

Interval bound propagation (IBP), layer by layer, in centre-radius form:

1. the observation map over the world set: every feature's interval (exact for the linear
   features, interval arithmetic for ``v cos psi``, ``v sin psi``); which vehicles are among
   the ``N`` nearest within range may change over the set — a vehicle whose membership is
   ambiguous is *possibly present*;
2. the two MLPs: ``Linear`` as ``(W c + b, |W| r)``, ``ReLU`` monotone;
3. attention: the output of each head is a convex combination (softmax weights) of the
   values of the present vehicles, so it lies in the per-dimension hull of the value intervals
   of every possibly present vehicle (the ego's included) — sound for any weights, the
   softmax is not needed; then the output projection;
4. the actor MLP, the action layer and the monotone ``tanh``; then ContinuousAction's clip and
   affine map to (accel_mps2, steering_rad).

Sound by construction (each step encloses its exact image); tightness is measured against
sampling in ``benchmarks/`` and the tests.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from reach import Interval
from reach.interval_arith import icos, isin
from rta.learning.obs import N_FEATURES, N_OTHERS, RANGE_M
from rta.world import WorldSet

__all__ = ["observation_bounds", "policy_action_bounds", "command_bounds"]

Box = tuple[np.ndarray, np.ndarray]  # (lower, upper)

# The network runs in float32: every bound is padded, layer by layer, by a relative margin
# that covers float32 rounding of a dot product of a few hundred terms (eps32 = 1.2e-7).
_F32 = 1e-5


def _imul(a: Box, b: Box) -> Box:
    p = np.stack([a[0] * b[0], a[0] * b[1], a[1] * b[0], a[1] * b[1]])
    return p.min(axis=0), p.max(axis=0)


def observation_bounds(ws: WorldSet, target_lane: int = 1) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(lower, upper, maybe)``: bounds of the ego row and of one row per possibly present
    other vehicle (shape ``(1 + M, F)``), and whether each row is certainly present (``False``)
    or possibly present (``True``). Rows are unordered: the network is permutation-invariant
    over the others."""
    e = ws.ego_set
    ex, ey, epsi, ev = (float(e.lower[i]) for i in range(4))
    Ex, Ey, Epsi, Ev = (float(e.upper[i]) for i in range(4))
    ce, se = icos((epsi, Epsi)), isin((epsi, Epsi))
    evx = _imul((np.array(ev), np.array(Ev)), (np.array(ce[0]), np.array(ce[1])))
    evy = _imul((np.array(ev), np.array(Ev)), (np.array(se[0]), np.array(se[1])))
    lo_rows = [[1.0, ey / 8.0, (ey - 4.0 * target_lane) / 4.0, float(evx[0]) / 20.0, float(evy[0]) / 20.0, ce[0], se[0]]]
    hi_rows = [[1.0, Ey / 8.0, (Ey - 4.0 * target_lane) / 4.0, float(evx[1]) / 20.0, float(evy[1]) / 20.0, ce[1], se[1]]]
    maybe = [False]
    # distance intervals of every other vehicle
    dmin, dmax = [], []
    for b in ws.other_sets:
        dx_lo, dx_hi = float(b.lower[0]) - Ex, float(b.upper[0]) - ex
        dy_lo, dy_hi = float(b.lower[1]) - Ey, float(b.upper[1]) - ey
        nx = 0.0 if dx_lo <= 0 <= dx_hi else min(abs(dx_lo), abs(dx_hi))
        ny = 0.0 if dy_lo <= 0 <= dy_hi else min(abs(dy_lo), abs(dy_hi))
        dmin.append(math.hypot(nx, ny))
        dmax.append(math.hypot(max(abs(dx_lo), abs(dx_hi)), max(abs(dy_lo), abs(dy_hi))))
    dmin_a, dmax_a = np.array(dmin), np.array(dmax)
    n = len(ws.other_sets)
    for i, b in enumerate(ws.other_sets):
        # certainly among the N nearest within range: at most N-1 others can be nearer
        can_be_nearer = int(np.sum(dmin_a < dmax_a[i])) - (1 if dmin_a[i] < dmax_a[i] else 0)
        certainly_out = dmin_a[i] > RANGE_M or int(np.sum(dmax_a < dmin_a[i])) >= N_OTHERS
        if certainly_out:
            continue
        sure = dmax_a[i] <= RANGE_M and can_be_nearer < N_OTHERS
        ox_lo, ox_hi = float(b.lower[0]) - Ex, float(b.upper[0]) - ex
        oy_lo, oy_hi = float(b.lower[1]) - Ey, float(b.upper[1]) - ey
        co, so = icos((float(b.lower[2]), float(b.upper[2]))), isin((float(b.lower[2]), float(b.upper[2])))
        ovx = _imul((np.array(b.lower[3]), np.array(b.upper[3])), (np.array(co[0]), np.array(co[1])))
        ovy = _imul((np.array(b.lower[3]), np.array(b.upper[3])), (np.array(so[0]), np.array(so[1])))
        lo_rows.append([1.0, ox_lo / RANGE_M, oy_lo / 8.0, (float(ovx[0]) - float(evx[1])) / 20.0, (float(ovy[0]) - float(evy[1])) / 20.0, co[0], so[0]])
        hi_rows.append([1.0, ox_hi / RANGE_M, oy_hi / 8.0, (float(ovx[1]) - float(evx[0])) / 20.0, (float(ovy[1]) - float(evy[0])) / 20.0, co[1], so[1]])
        maybe.append(not sure)
    del n
    lo = np.clip(np.array(lo_rows, dtype=np.float64), -5.0, 5.0)
    hi = np.clip(np.array(hi_rows, dtype=np.float64), -5.0, 5.0)
    return lo, hi, np.array(maybe)


def _linear(layer: Any, lo: np.ndarray, hi: np.ndarray) -> Box:
    return _affine(layer.weight.detach().double().numpy(), layer.bias.detach().double().numpy(), lo, hi)


def _mlp(seq: Any, lo: np.ndarray, hi: np.ndarray) -> Box:
    from torch import nn

    for layer in seq:
        if isinstance(layer, nn.Linear):
            lo, hi = _linear(layer, lo, hi)
        elif isinstance(layer, nn.ReLU):
            lo, hi = np.maximum(lo, 0.0), np.maximum(hi, 0.0)
        elif isinstance(layer, nn.Tanh):
            lo, hi = np.tanh(lo), np.tanh(hi)
        else:
            raise TypeError(f"bounds: unsupported layer {type(layer).__name__}")
    return lo, hi


def _affine(W: np.ndarray, b: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> Box:
    """``W x + b`` over the box ``[lo, hi]``, in centre-radius form, with an outward rounding
    margin. Sound."""
    c = 0.5 * (lo + hi)
    r = 0.5 * (hi - lo)
    cc = c @ W.T + b
    rr = r @ np.abs(W.T)
    pad = _F32 * (1.0 + np.abs(cc) + rr)
    return cc - rr - pad, cc + rr + pad


def _convex_combination_bounds(w_lo: np.ndarray, w_hi: np.ndarray, v_lo: np.ndarray, v_hi: np.ndarray) -> Box:
    """Bounds of ``sum_i w_i v_i`` over ``sum_i w_i = 1``, ``w_i in [w_lo_i, w_hi_i]``,
    ``v_i in [v_lo_i, v_hi_i]`` (per output dimension; exact for these box constraints: the
    maximum puts the largest admissible weights on the largest upper values, greedily)."""
    m, d = v_lo.shape
    out_lo = np.empty(d)
    out_hi = np.empty(d)
    base = w_lo.sum()
    for sense, vals, out in ((1.0, v_hi, out_hi), (-1.0, v_lo, out_lo)):
        order = np.argsort(-sense * vals, axis=0)  # (m, d): best first
        for k in range(d):
            w = w_lo.copy()
            left = 1.0 - base
            for i in order[:, k]:
                add = min(w_hi[i] - w_lo[i], max(left, 0.0))
                w[i] += add
                left -= add
                if left <= 0:
                    break
            out[k] = float(w @ vals[:, k])
    pad = _F32 * (1.0 + np.abs(out_lo) + np.abs(out_hi))
    return out_lo - pad, out_hi + pad


def _softmax_weight_bounds(s_lo: np.ndarray, s_hi: np.ndarray, maybe: np.ndarray) -> Box:
    """Bounds of the softmax weights for score intervals ``[s_lo, s_hi]``: ``exp(l_i) /
    (exp(l_i) + sum_j exp(u_j))`` to ``exp(u_i) / (exp(u_i) + sum_{j sure} exp(l_j))``; a
    possibly present key may drop out (lower weight 0, left out of the lower sums). On
    overflow, any convex combination. Sound."""
    shift = float(s_hi.max())
    el, eh = np.exp(s_lo - shift), np.exp(s_hi - shift)
    sure = ~maybe
    w_lo = np.empty_like(el)
    w_hi = np.empty_like(eh)
    with np.errstate(invalid="ignore", divide="ignore", over="ignore"):  # 0/0 or inf/inf: handled below
        for i in range(len(el)):
            others_hi = eh.sum() - eh[i]
            others_lo_sure = (el * sure).sum() - (el[i] if sure[i] else 0.0)
            w_lo[i] = 0.0 if maybe[i] else el[i] / (el[i] + others_hi)
            w_hi[i] = eh[i] / (eh[i] + others_lo_sure)
    w_hi = np.minimum(w_hi, 1.0)
    if not (np.all(np.isfinite(w_lo)) and np.all(np.isfinite(w_hi))):
        return np.zeros_like(el), np.ones_like(eh)
    return w_lo, w_hi


def _attention_output(att: Any, scores: list[Box], v_lo: np.ndarray, v_hi: np.ndarray, maybe: np.ndarray) -> Box:
    """From per-head score intervals and value intervals to bounds of the attention output:
    softmax weight bounds, the extreme convex combinations, the output projection. Sound."""
    dh = att.embed_dim // att.num_heads
    head_lo, head_hi = [], []
    for h, (s_lo, s_hi) in enumerate(scores):
        sl = slice(h * dh, (h + 1) * dh)
        w_lo, w_hi = _softmax_weight_bounds(s_lo, s_hi, maybe)
        lo, hi = _convex_combination_bounds(w_lo, w_hi, v_lo[:, sl], v_hi[:, sl])
        head_lo.append(lo)
        head_hi.append(hi)
    Wo = att.out_proj.weight.detach().double().numpy()
    bo = att.out_proj.bias.detach().double().numpy()
    return _affine(Wo, bo, np.concatenate(head_lo), np.concatenate(head_hi))


def attention_bounds(att: Any, q_lo: np.ndarray, q_hi: np.ndarray, kv_lo: np.ndarray, kv_hi: np.ndarray, maybe: np.ndarray) -> Box:
    """Bounds of ``MultiheadAttention(query=ego, keys=values=kv)`` (one query).

    Per head: score intervals ``q.k / sqrt(d)`` by interval products; softmax weight
    intervals ``exp(l_i) / (exp(l_i) + sum_j exp(u_j))`` to ``exp(u_i) / (exp(u_i) +
    sum_j exp(l_j))`` (a possibly present key may drop out: its lower weight is 0 and it is
    left out of the others' denominators' lower sums); the output is bounded by the exact
    maximum / minimum of a convex combination under those weight bounds; then the output
    projection.
    """
    E = att.embed_dim
    H = att.num_heads
    dh = E // H
    W_in = att.in_proj_weight.detach().double().numpy()
    b_in = att.in_proj_bias.detach().double().numpy()
    qc_lo, qc_hi = _affine(W_in[:E], b_in[:E], q_lo, q_hi)
    k_lo, k_hi = _affine(W_in[E : 2 * E], b_in[E : 2 * E], kv_lo, kv_hi)
    v_lo, v_hi = _affine(W_in[2 * E :], b_in[2 * E :], kv_lo, kv_hi)
    scale = 1.0 / math.sqrt(dh)
    scores: list[Box] = []
    for h in range(H):
        sl = slice(h * dh, (h + 1) * dh)
        ql, qh = qc_lo[sl], qc_hi[sl]
        kl, kh = k_lo[:, sl], k_hi[:, sl]
        p = np.stack([ql * kl, ql * kh, qh * kl, qh * kh])
        s_lo = p.min(axis=0).sum(axis=1) * scale
        s_hi = p.max(axis=0).sum(axis=1) * scale
        scores.append((s_lo, s_hi))
    return _attention_output(att, scores, v_lo, v_hi, maybe)


def policy_action_bounds(policy: Any, obs_lo: np.ndarray, obs_hi: np.ndarray, maybe: np.ndarray) -> Box:
    """Bounds of the deterministic action (the tanh of the mean), in [-1, 1]^2."""
    fx = policy.features_extractor
    e_lo, e_hi = _mlp(fx.ego_mlp, obs_lo[:1], obs_hi[:1])
    if obs_lo.shape[0] > 1:
        o_lo, o_hi = _mlp(fx.others_mlp, obs_lo[1:], obs_hi[1:])
        kv_lo = np.vstack([e_lo, o_lo])
        kv_hi = np.vstack([e_hi, o_hi])
    else:
        kv_lo, kv_hi = e_lo, e_hi
    att = fx.attention
    a_lo, a_hi = attention_bounds(att, e_lo[0], e_hi[0], kv_lo, kv_hi, maybe)
    feat_lo = np.concatenate([e_lo[0], a_lo])
    feat_hi = np.concatenate([e_hi[0], a_hi])
    pi_lo, pi_hi = _mlp(policy.mlp_extractor.policy_net, feat_lo, feat_hi)
    act_lo, act_hi = _mlp(policy.action_net, pi_lo, pi_hi)
    return _finite_action_box(act_lo, act_hi)


def _finite_action_box(lo: np.ndarray, hi: np.ndarray) -> Box:
    """Pad for float32 rounding of the output, clip to the action range; a non-finite bound
    (overflow) becomes the whole range."""
    lo = np.where(np.isfinite(lo), np.clip(lo - _F32, -1.0, 1.0), -1.0)
    hi = np.where(np.isfinite(hi), np.clip(hi + _F32, -1.0, 1.0), 1.0)
    return lo, hi


def command_bounds(ppo: Any, ws: WorldSet, method: str = "ibp") -> Interval:
    """A sound box over (accel_mps2, steering_rad) for every world state of ``ws``.

    ``method``: ``"ibp"`` (interval bound propagation, a few ms), ``"deepz"`` (zonotopes
    through the MLPs, tens of ms, much tighter for small sets), or ``"both"`` (their
    intersection; both are sound)."""
    if method not in ("ibp", "deepz", "both"):
        raise ValueError(f"command_bounds: expected method 'ibp', 'deepz' or 'both', got {method!r}")
    lo, hi, maybe = observation_bounds(ws, ppo.target_lane)
    a_lo, a_hi = np.full(2, -1.0), np.full(2, 1.0)
    if method in ("ibp", "both"):
        i_lo, i_hi = policy_action_bounds(ppo.policy, lo, hi, maybe)
        a_lo, a_hi = np.maximum(a_lo, i_lo), np.minimum(a_hi, i_hi)
    if method in ("deepz", "both"):
        z_lo, z_hi = policy_action_bounds_deepz(ppo.policy, lo, hi, maybe)
        a_lo, a_hi = np.maximum(a_lo, z_lo), np.minimum(a_hi, z_hi)
    lim = ppo.limits
    acc = lim.accel_min_mps2 + (np.array([a_lo[0], a_hi[0]]) + 1) / 2 * (lim.accel_max_mps2 - lim.accel_min_mps2)
    st = np.array([a_lo[1], a_hi[1]]) * lim.steering_max_rad
    return Interval([acc[0], st[0]], [acc[1], st[1]])


__all__ += ["N_FEATURES"]


# ---------------------------------------------------------------------------------------
# zonotope (DeepZ) propagation through the MLPs, interval attention in between


class _Z:
    """A zonotope ``c + G e`` over shared noise symbols (rows = neurons)."""

    __slots__ = ("c", "G")

    def __init__(self, c: np.ndarray, G: np.ndarray) -> None:
        self.c = c
        self.G = G

    def bounds(self) -> Box:
        r = np.abs(self.G).sum(axis=1)
        return self.c - r, self.c + r


def _z_linear(layer: Any, z: _Z) -> _Z:
    W = layer.weight.detach().double().numpy()
    b = layer.bias.detach().double().numpy()
    c = W @ z.c + b
    G = W @ z.G
    pad = _F32 * (1.0 + np.abs(c) + np.abs(G).sum(axis=1))
    return _Z(c, np.hstack([G, np.diag(pad)]))


def _z_relu(z: _Z) -> _Z:
    lo, hi = z.bounds()
    c = z.c.copy()
    G = z.G.copy()
    dead = hi <= 0
    c[dead] = 0.0
    G[dead] = 0.0
    cross = (lo < 0) & (hi > 0)
    lam = np.zeros_like(lo)
    lam[cross] = hi[cross] / (hi[cross] - lo[cross])
    mu = -lam * lo / 2.0
    c[cross] = lam[cross] * c[cross] + mu[cross]
    G[cross] = lam[cross, None] * G[cross]
    new = np.zeros((len(c), int(cross.sum())))
    new[np.nonzero(cross)[0], np.arange(int(cross.sum()))] = mu[cross]
    return _Z(c, np.hstack([G, new]))


def _z_mlp(seq: Any, z: _Z) -> _Z:
    from torch import nn

    for layer in seq:
        if isinstance(layer, nn.Linear):
            z = _z_linear(layer, z)
        elif isinstance(layer, nn.ReLU):
            z = _z_relu(z)
        else:
            raise TypeError(f"bounds: unsupported layer {type(layer).__name__}")
    return z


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
    lin = policy.action_net[0]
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
