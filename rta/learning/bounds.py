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
from rta.learning.obs import LANE_W, N_FEATURES, N_OTHERS, RANGE_M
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
    lo_rows = [
        [1.0, ey / 8.0, (ey - LANE_W * target_lane) / LANE_W, float(evx[0]) / 20.0, float(evy[0]) / 20.0, ce[0], se[0]]
    ]
    hi_rows = [
        [1.0, Ey / 8.0, (Ey - LANE_W * target_lane) / LANE_W, float(evx[1]) / 20.0, float(evy[1]) / 20.0, ce[1], se[1]]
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
                oy_lo / 8.0,
                (float(ovx[0]) - float(evx[1])) / 20.0,
                (float(ovy[0]) - float(evy[1])) / 20.0,
                co[0],
                so[0],
            ]
        )
        hi_rows.append(
            [
                1.0,
                ox_hi / RANGE_M,
                oy_hi / 8.0,
                (float(ovx[1]) - float(evx[0])) / 20.0,
                (float(ovy[1]) - float(evy[0])) / 20.0,
                co[1],
                so[1],
            ]
        )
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


def command_bounds(ppo: Any, ws: WorldSet, method: str = "ibp") -> Interval:
    """A sound box over (accel_mps2, steering_rad) for every world state of ``ws``.

    ``method``: ``"ibp"`` (interval bound propagation, a few ms), ``"deepz"`` (zonotopes
    through the MLPs, tens of ms, much tighter for small sets), ``"both"`` (their
    intersection; both are sound), or ``"deept"`` (affine forms through the whole network,
    attention and softmax included, intersected with IBP; where the present vehicles are not
    certain it falls back to ``"both"``)."""
    if method not in ("ibp", "deepz", "both", "deept"):
        raise ValueError(f"command_bounds: expected method 'ibp', 'deepz', 'both' or 'deept', got {method!r}")
    lo, hi, maybe = observation_bounds(ws, ppo.target_lane)
    a_lo, a_hi = np.full(2, -1.0), np.full(2, 1.0)
    if method == "deept":
        t = policy_action_bounds_deept(ppo.policy, ws, ppo.target_lane)
        if t is None:
            method = "both"
        else:
            i_lo, i_hi = policy_action_bounds(ppo.policy, lo, hi, maybe)
            a_lo, a_hi = np.maximum(np.maximum(a_lo, i_lo), t[0]), np.minimum(np.minimum(a_hi, i_hi), t[1])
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


# ---------------------------------------------------------------------------------------
# zonotopes through the whole network, attention included (DeepT-style)
#
# Every quantity is an affine form ``c + G e`` over one growing list of noise symbols in
# [-1, 1]: first one symbol per uncertain state coordinate of every vehicle of the world set
# (so the ego's uncertainty is shared by every relative feature, as it is in the observation),
# then the remainders of each linearisation and the ReLU relaxations. Nonlinear steps are
# linearised at the centre with a rigorous Lagrange remainder (a fresh symbol):
#
# * ``v cos psi``, ``v sin psi``, ``cos psi``, ``sin psi`` of the observation (second
#   derivatives bounded by interval arithmetic over the box);
# * the score ``q . k``: bilinear, the quadratic part bounded by ``sum_d r_q,d r_k,d``;
# * the softmax: first order ``w0 + J ds`` (``J = diag(w0) - w0 w0^T``) plus the second-order
#   remainder ``1/2 ds^T H(xi) ds`` with ``|H_ijk|`` bounded over the score box through the
#   (sound) weight intervals of :func:`_softmax_weight_bounds`;
# * the products ``w_i v_i``: bilinear as the score.


class _Syms:
    """The shared noise-symbol space: every form's ``G`` has ``n`` columns (padded lazily)."""

    def __init__(self, n: int) -> None:
        self.n = n

    def fresh(self, radii: np.ndarray) -> tuple[int, np.ndarray]:
        """Allocate one new symbol per entry of ``radii``; returns (first column, radii)."""
        start = self.n
        self.n += len(radii)
        return start, radii


def _pad(G: np.ndarray, n: int) -> np.ndarray:
    if G.shape[1] == n:
        return G
    out = np.zeros((G.shape[0], n))
    out[:, : G.shape[1]] = G
    return out


def _with_fresh(c: np.ndarray, G: np.ndarray, rad: np.ndarray, syms: _Syms) -> tuple[np.ndarray, np.ndarray]:
    """``(c, G)`` plus one fresh symbol of radius ``rad[i]`` for each row ``i`` with rad > 0."""
    nz = np.nonzero(rad > 0)[0]
    if len(nz) == 0:
        return c, G
    start, _ = syms.fresh(rad[nz])
    G = _pad(G, syms.n)
    G[nz, start + np.arange(len(nz))] = rad[nz]
    return c, G


def _observation_forms(ws: WorldSet, target_lane: int) -> tuple[np.ndarray, np.ndarray, _Syms] | None:
    """The observation rows as affine forms ``(C (rows, F), G (rows, F, n))`` over the world
    set's noise symbols (plus linearisation remainders), or ``None`` where the set of present
    vehicles is not certain or a feature may reach the observation's clip at ±5 (the caller
    falls back to the interval observation)."""
    lo, hi, maybe = observation_bounds(ws, target_lane)
    if bool(np.any(maybe)) or bool(np.any(lo <= -5.0)) or bool(np.any(hi >= 5.0)):
        return None
    boxes = [ws.ego_set, *ws.other_sets]
    # which vehicles are the present rows (certain, by the check above): the nominal's order
    ego = ws.nominal.ego
    d = np.array([math.hypot(o.x_m - ego.x_m, o.y_m - ego.y_m) for o in ws.nominal.others])
    order = [int(i) for i in np.argsort(d, kind="stable") if d[i] <= RANGE_M][:N_OTHERS] if len(d) else []
    if len(order) != lo.shape[0] - 1:
        return None
    # one symbol per uncertain coordinate of the vehicles that matter (ego first)
    vehicles = [0] + [1 + i for i in order]
    col: dict[tuple[int, int], int] = {}
    for k in vehicles:
        r = 0.5 * (boxes[k].upper - boxes[k].lower)
        for dim in range(4):
            if r[dim] > 0:
                col[(k, dim)] = len(col)
    syms = _Syms(len(col))

    def coord(k: int, dim: int) -> tuple[float, np.ndarray]:
        b = boxes[k]
        g = np.zeros(syms.n)
        if (k, dim) in col:
            g[col[(k, dim)]] = 0.5 * float(b.upper[dim] - b.lower[dim])
        return 0.5 * float(b.lower[dim] + b.upper[dim]), g

    def trig(k: int) -> dict[str, tuple[float, np.ndarray]]:
        """cos, sin, v cos, v sin of vehicle k as affine forms with remainders."""
        b = boxes[k]
        pc, pg = coord(k, 2)
        vc, vg = coord(k, 3)
        rp = 0.5 * float(b.upper[2] - b.lower[2])
        rv = 0.5 * float(b.upper[3] - b.lower[3])
        c_i, s_i = icos((float(b.lower[2]), float(b.upper[2]))), isin((float(b.lower[2]), float(b.upper[2])))
        amax = lambda iv: max(abs(iv[0]), abs(iv[1]))  # noqa: E731
        vmax = max(abs(float(b.lower[3])), abs(float(b.upper[3])))
        out = {}
        cp, sp = math.cos(pc), math.sin(pc)
        for name, cen, grad_p, grad_v, rem in (
            ("cos", cp, -sp, 0.0, 0.5 * amax(c_i) * rp * rp),
            ("sin", sp, cp, 0.0, 0.5 * amax(s_i) * rp * rp),
            ("vcos", vc * cp, -vc * sp, cp, amax(s_i) * rv * rp + 0.5 * vmax * amax(c_i) * rp * rp),
            ("vsin", vc * sp, vc * cp, sp, amax(c_i) * rv * rp + 0.5 * vmax * amax(s_i) * rp * rp),
        ):
            g = grad_p * pg + grad_v * vg
            if rem > 0:
                start, _ = syms.fresh(np.array([rem * (1.0 + 1e-9)]))
                g = np.concatenate([g, np.zeros(syms.n - len(g))])
                g[start] = rem * (1.0 + 1e-9) + 1e-15
            out[name] = (cen, g)
        return out

    rows_c: list[list[float]] = []
    rows_g: list[list[np.ndarray]] = []
    et = trig(0)
    exc, exg = coord(0, 0)
    eyc, eyg = coord(0, 1)
    rows_c.append([1.0, eyc / 8.0, (eyc - LANE_W * target_lane) / LANE_W, et["vcos"][0] / 20.0, et["vsin"][0] / 20.0,
                   et["cos"][0], et["sin"][0]])
    rows_g.append(
        [np.zeros(0), eyg / 8.0, eyg / LANE_W, et["vcos"][1] / 20.0, et["vsin"][1] / 20.0, et["cos"][1], et["sin"][1]]
    )
    for i in order:
        k = 1 + i
        ot = trig(k)
        oxc, oxg = coord(k, 0)
        oyc, oyg = coord(k, 1)

        def sub(a: np.ndarray, b: np.ndarray) -> np.ndarray:
            n = max(len(a), len(b))
            return np.pad(a, (0, n - len(a))) - np.pad(b, (0, n - len(b)))

        rows_c.append([1.0, (oxc - exc) / RANGE_M, (oyc - eyc) / 8.0, (ot["vcos"][0] - et["vcos"][0]) / 20.0,
                       (ot["vsin"][0] - et["vsin"][0]) / 20.0, ot["cos"][0], ot["sin"][0]])
        rows_g.append(
            [
                np.zeros(0),
                sub(oxg, exg) / RANGE_M,
                sub(oyg, eyg) / 8.0,
                sub(ot["vcos"][1], et["vcos"][1]) / 20.0,
                sub(ot["vsin"][1], et["vsin"][1]) / 20.0,
                ot["cos"][1],
                ot["sin"][1],
            ]
        )
    n = syms.n
    C = np.array(rows_c)
    G = np.zeros((len(rows_c), N_FEATURES, n))
    for row, gs in enumerate(rows_g):
        for f, g in enumerate(gs):
            G[row, f, : len(g)] = g
    # float32 rounding of the observation itself: a relative margin on every feature
    pad = 1e-6 * (1.0 + np.abs(C) + np.abs(G).sum(axis=2))
    start, _ = syms.fresh(pad.ravel())
    G = np.concatenate([G, np.zeros((len(rows_c), N_FEATURES, syms.n - n))], axis=2)
    G.reshape(len(rows_c) * N_FEATURES, -1)[np.arange(pad.size), start + np.arange(pad.size)] = pad.ravel()
    return C, G, syms


def _f_linear(
    layer_or_W: Any, c: np.ndarray, G: np.ndarray, syms: _Syms, b: np.ndarray | None = None
) -> tuple[np.ndarray, np.ndarray]:
    if b is None:
        W = layer_or_W.weight.detach().double().numpy()
        b = layer_or_W.bias.detach().double().numpy()
    else:
        W = layer_or_W
    G = _pad(G, syms.n)
    c2 = W @ c + b
    G2 = W @ G
    pad = _F32 * (1.0 + np.abs(c2) + np.abs(G2).sum(axis=1))
    return _with_fresh(c2, G2, pad, syms)


def _f_relu(c: np.ndarray, G: np.ndarray, syms: _Syms) -> tuple[np.ndarray, np.ndarray]:
    r = np.abs(G).sum(axis=1)
    lo, hi = c - r, c + r
    c = c.copy()
    G = G.copy()
    dead = hi <= 0
    c[dead] = 0.0
    G[dead] = 0.0
    cross = (lo < 0) & (hi > 0)
    lam = np.where(cross, hi / np.where(cross, hi - lo, 1.0), 0.0)
    mu = -lam * lo / 2.0
    c[cross] = lam[cross] * c[cross] + mu[cross]
    G[cross] = lam[cross, None] * G[cross]
    return _with_fresh(c, G, np.where(cross, mu, 0.0), syms)


def _f_mlp(seq: Any, c: np.ndarray, G: np.ndarray, syms: _Syms) -> tuple[np.ndarray, np.ndarray]:
    from torch import nn

    for layer in seq:
        if isinstance(layer, nn.Linear):
            c, G = _f_linear(layer, c, G, syms)
        elif isinstance(layer, nn.ReLU):
            c, G = _f_relu(c, G, syms)
        else:
            raise TypeError(f"bounds: unsupported layer {type(layer).__name__}")
    return c, G


def _f_product(ca: float, ga: np.ndarray, cb: np.ndarray, gb: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``a * b`` for a scalar form ``a`` and a vector form ``b`` (rows): first-order part and the
    radius of the quadratic remainder per row."""
    c = ca * cb
    G = ca * gb + np.outer(cb, ga)
    rem = np.abs(ga).sum() * np.abs(gb).sum(axis=1)
    return c, G, rem


def _softmax_hessian_abs(w_lo: np.ndarray, w_hi: np.ndarray) -> np.ndarray:
    """``max |d^2 w_i / ds_j ds_k|`` over the weight box, shape (m, m, m): the Hessian
    ``w_i (d_ik - w_k)(d_ij - w_j) - w_i w_j (d_jk - w_k)`` in interval arithmetic."""
    m = len(w_lo)
    eye = np.eye(m)
    Wi = (w_lo[:, None, None], w_hi[:, None, None])
    Wj = (w_lo[None, :, None], w_hi[None, :, None])
    Wk = (w_lo[None, None, :], w_hi[None, None, :])

    def sub_from(delta: np.ndarray, iv: tuple[np.ndarray, np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
        return delta - iv[1], delta - iv[0]

    def mul(a: tuple[np.ndarray, np.ndarray], b: tuple[np.ndarray, np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
        p = [a[0] * b[0], a[0] * b[1], a[1] * b[0], a[1] * b[1]]
        return np.minimum.reduce(p), np.maximum.reduce(p)

    t1 = mul(mul(Wi, sub_from(eye[:, None, :], Wk)), sub_from(eye[:, :, None], Wj))
    t2 = mul(mul(Wi, Wj), sub_from(eye[None, :, :], Wk))
    lo, hi = t1[0] - t2[1], t1[1] - t2[0]
    return np.maximum(np.abs(lo), np.abs(hi))


def _f_attention(
    att: Any, rows_c: list[np.ndarray], rows_G: list[np.ndarray], syms: _Syms
) -> tuple[np.ndarray, np.ndarray]:
    """The attention output (ego query, keys and values the ego and the present others) as an
    affine form; see the section comment. Sound."""
    E = att.embed_dim
    H = att.num_heads
    dh = E // H
    W_in = att.in_proj_weight.detach().double().numpy()
    b_in = att.in_proj_bias.detach().double().numpy()
    q_c, q_G = _f_linear(W_in[:E], rows_c[0], rows_G[0], syms, b_in[:E])
    ks = [_f_linear(W_in[E : 2 * E], c, G, syms, b_in[E : 2 * E]) for c, G in zip(rows_c, rows_G, strict=True)]
    vs = [_f_linear(W_in[2 * E :], c, G, syms, b_in[2 * E :]) for c, G in zip(rows_c, rows_G, strict=True)]
    m = len(rows_c)
    scale = 1.0 / math.sqrt(dh)
    heads_c, heads_G, heads_rem = [], [], []
    for h in range(H):
        sl = slice(h * dh, (h + 1) * dh)
        n = syms.n
        qc, qG = q_c[sl], _pad(q_G, n)[sl]
        rq = np.abs(qG).sum(axis=1)
        s_c = np.empty(m)
        s_G = np.zeros((m, n))
        s_rem = np.empty(m)
        for i, (kc_full, kG_full) in enumerate(ks):
            kc, kG = kc_full[sl], _pad(kG_full, n)[sl]
            s_c[i] = float(qc @ kc) * scale
            s_G[i] = (qc @ kG + kc @ qG) * scale
            quad = float(rq @ np.abs(kG).sum(axis=1)) * scale
            s_rem[i] = quad + _F32 * (1.0 + abs(s_c[i]) + np.abs(s_G[i]).sum() + quad)
        s_c, s_G = _with_fresh(s_c, s_G, s_rem, syms)
        s_r = np.abs(s_G).sum(axis=1)
        # softmax: w0 + J ds + remainder
        z = np.exp(s_c - s_c.max())
        w0 = z / z.sum()
        J = np.diag(w0) - np.outer(w0, w0)
        w_lo, w_hi = _softmax_weight_bounds(s_c - s_r, s_c + s_r, np.zeros(m, dtype=bool))
        Hmax = _softmax_hessian_abs(w_lo, w_hi)
        w_rem = 0.5 * np.einsum("ijk,j,k->i", Hmax, s_r, s_r)
        w_rem = w_rem * (1.0 + 1e-9) + 1e-12
        w_c, w_G = _with_fresh(w0, J @ s_G, w_rem, syms)
        # output of the head: sum_i w_i v_i
        n = syms.n
        w_G = _pad(w_G, n)
        o_c = np.zeros(dh)
        o_G = np.zeros((dh, n))
        o_rem = np.zeros(dh)
        for i, (vc_full, vG_full) in enumerate(vs):
            c, G, rem = _f_product(float(w_c[i]), w_G[i], vc_full[sl], _pad(vG_full, n)[sl])
            o_c += c
            o_G += G
            o_rem += rem
        o_rem += _F32 * (1.0 + np.abs(o_c) + np.abs(o_G).sum(axis=1))
        heads_c.append(o_c)
        heads_G.append(o_G)
        heads_rem.append(o_rem)
    n = syms.n
    c = np.concatenate(heads_c)
    G = np.vstack([_pad(g, n) for g in heads_G])
    c, G = _with_fresh(c, G, np.concatenate(heads_rem), syms)
    return _f_linear(att.out_proj, c, G, syms)


def policy_action_bounds_deept(policy: Any, ws: WorldSet, target_lane: int) -> Box | None:
    """Bounds of the deterministic action with affine forms through the whole network
    (observation, MLPs, attention, actor); ``None`` where :func:`_observation_forms` declines."""
    forms = _observation_forms(ws, target_lane)
    if forms is None:
        return None
    C, G, syms = forms
    fx = policy.features_extractor
    rows_c, rows_G = [], []
    for r in range(C.shape[0]):
        seq = fx.ego_mlp if r == 0 else fx.others_mlp
        c, g = _f_mlp(seq, C[r], G[r], syms)
        rows_c.append(c)
        rows_G.append(g)
    a_c, a_G = _f_attention(fx.attention, rows_c, rows_G, syms)
    n = syms.n
    f_c = np.concatenate([rows_c[0], a_c])
    f_G = np.vstack([_pad(rows_G[0], n), _pad(a_G, n)])
    p_c, p_G = _f_mlp(policy.mlp_extractor.policy_net, f_c, f_G, syms)
    o_c, o_G = _f_linear(policy.action_net[0], p_c, p_G, syms)
    r = np.abs(o_G).sum(axis=1)
    return _finite_action_box(np.tanh(o_c - r), np.tanh(o_c + r))
