"""Interval bound propagation (IBP) of the attention PPO over a world set, and the pieces the
tighter tiers share: the observation's interval map, the affine step with its float32 margin,
the softmax weight bounds, the extreme convex combinations, the action box.

The steps, in centre-radius form (see :mod:`rta.learning.bounds` for the whole):

1. the observation map over the world set: every feature's interval (exact for the linear
   features, interval arithmetic for ``v cos psi``, ``v sin psi``); which vehicles are among
   the ``N`` nearest within range may change over the set — a vehicle whose membership is
   ambiguous is *possibly present*;
2. the two MLPs: ``Linear`` as ``(W c + b, |W| r)``, ``ReLU`` monotone;
3. attention: the output of each head is a convex combination (softmax weights) of the
   values of the present vehicles, so it lies in the per-dimension hull of the value intervals
   of every possibly present vehicle (the ego's included) — sound for any weights, the
   softmax is not needed; then the output projection;
4. the actor MLP, the action layer and the monotone ``tanh``.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from reach.interval_arith import icos, isin
from rta.learning.crown import Layer, ibp_activation, layers_of, propagate
from rta.learning.obs import LANE_W, N_OTHERS, OBS_CLIP, RANGE_M, V_SCALE_MPS, Y_SCALE_M
from rta.world import WorldSet

__all__ = ["observation_bounds", "attention_bounds", "policy_action_bounds", "Box"]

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
    lo_rows = [
        [
            1.0,
            ey / Y_SCALE_M,
            (ey - LANE_W * target_lane) / LANE_W,
            float(evx[0]) / V_SCALE_MPS,
            float(evy[0]) / V_SCALE_MPS,
            ce[0],
            se[0],
        ]
    ]
    hi_rows = [
        [
            1.0,
            Ey / Y_SCALE_M,
            (Ey - LANE_W * target_lane) / LANE_W,
            float(evx[1]) / V_SCALE_MPS,
            float(evy[1]) / V_SCALE_MPS,
            ce[1],
            se[1],
        ]
    ]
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
        lo_rows.append(
            [
                1.0,
                ox_lo / RANGE_M,
                oy_lo / Y_SCALE_M,
                (float(ovx[0]) - float(evx[1])) / V_SCALE_MPS,
                (float(ovy[0]) - float(evy[1])) / V_SCALE_MPS,
                co[0],
                so[0],
            ]
        )
        hi_rows.append(
            [
                1.0,
                ox_hi / RANGE_M,
                oy_hi / Y_SCALE_M,
                (float(ovx[1]) - float(evx[0])) / V_SCALE_MPS,
                (float(ovy[1]) - float(evy[0])) / V_SCALE_MPS,
                co[1],
                so[1],
            ]
        )
        maybe.append(not sure)
    del n
    lo = np.clip(np.array(lo_rows, dtype=np.float64), -OBS_CLIP, OBS_CLIP)
    hi = np.clip(np.array(hi_rows, dtype=np.float64), -OBS_CLIP, OBS_CLIP)
    return lo, hi, np.array(maybe)



def _ibp_linear(layer: Layer, box: Box) -> Box:
    assert layer.W is not None and layer.b is not None
    return _affine(layer.W, layer.b, *box)


def _mlp(seq: Any, lo: np.ndarray, hi: np.ndarray) -> Box:
    return propagate(layers_of(seq), (lo, hi), _ibp_linear, ibp_activation)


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


def attention_bounds(
    att: Any, q_lo: np.ndarray, q_hi: np.ndarray, kv_lo: np.ndarray, kv_hi: np.ndarray, maybe: np.ndarray
) -> Box:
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

