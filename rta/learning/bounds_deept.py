"""The attention PPO's bound with affine forms through the whole network, attention and
softmax included (DeepT-style; ``command_bounds(..., "deept")``)."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from reach.interval_arith import icos, isin
from rta.learning.bounds_ibp import _F32, Box, _finite_action_box, _softmax_weight_bounds, observation_bounds
from rta.learning.crown import Layer, deepz_relu, layers_of, propagate
from rta.learning.obs import LANE_W, N_FEATURES, N_OTHERS, OBS_CLIP, RANGE_M, V_SCALE_MPS, Y_SCALE_M
from rta.world import WorldSet

__all__ = ["policy_action_bounds_deept"]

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
    vehicles is not certain or a feature may reach the observation's clip at ±OBS_CLIP (the caller
    falls back to the interval observation)."""
    lo, hi, maybe = observation_bounds(ws, target_lane)
    if bool(np.any(maybe)) or bool(np.any(lo <= -OBS_CLIP)) or bool(np.any(hi >= OBS_CLIP)):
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
    rows_c.append(
        [
            1.0,
            eyc / Y_SCALE_M,
            (eyc - LANE_W * target_lane) / LANE_W,
            et["vcos"][0] / V_SCALE_MPS,
            et["vsin"][0] / V_SCALE_MPS,
            et["cos"][0],
            et["sin"][0],
        ]
    )
    rows_g.append(
        [
            np.zeros(0),
            eyg / Y_SCALE_M,
            eyg / LANE_W,
            et["vcos"][1] / V_SCALE_MPS,
            et["vsin"][1] / V_SCALE_MPS,
            et["cos"][1],
            et["sin"][1],
        ]
    )
    for i in order:
        k = 1 + i
        ot = trig(k)
        oxc, oxg = coord(k, 0)
        oyc, oyg = coord(k, 1)

        def sub(a: np.ndarray, b: np.ndarray) -> np.ndarray:
            n = max(len(a), len(b))
            return np.pad(a, (0, n - len(a))) - np.pad(b, (0, n - len(b)))

        rows_c.append(
            [
                1.0,
                (oxc - exc) / RANGE_M,
                (oyc - eyc) / Y_SCALE_M,
                (ot["vcos"][0] - et["vcos"][0]) / V_SCALE_MPS,
                (ot["vsin"][0] - et["vsin"][0]) / V_SCALE_MPS,
                ot["cos"][0],
                ot["sin"][0],
            ]
        )
        rows_g.append(
            [
                np.zeros(0),
                sub(oxg, exg) / RANGE_M,
                sub(oyg, eyg) / Y_SCALE_M,
                sub(ot["vcos"][1], et["vcos"][1]) / V_SCALE_MPS,
                sub(ot["vsin"][1], et["vsin"][1]) / V_SCALE_MPS,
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


def _f_linear(W: np.ndarray, b: np.ndarray, c: np.ndarray, G: np.ndarray, syms: _Syms) -> tuple[np.ndarray, np.ndarray]:
    G = _pad(G, syms.n)
    c2 = W @ c + b
    G2 = W @ G
    pad = _F32 * (1.0 + np.abs(c2) + np.abs(G2).sum(axis=1))
    return _with_fresh(c2, G2, pad, syms)


def _f_mlp(seq: Any, c: np.ndarray, G: np.ndarray, syms: _Syms) -> tuple[np.ndarray, np.ndarray]:
    def linear(layer: Layer, form: tuple[np.ndarray, np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
        assert layer.W is not None and layer.b is not None
        return _f_linear(layer.W, layer.b, *form, syms)

    def relu(layer: Layer, form: tuple[np.ndarray, np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
        if layer.kind != "relu":
            raise TypeError(f"bounds: unsupported layer {layer.kind!r}")
        c, G, cross, mu = deepz_relu(*form)
        return _with_fresh(c, G, np.where(cross, mu, 0.0), syms)

    return propagate(layers_of(seq), (c, G), linear, relu)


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
    q_c, q_G = _f_linear(W_in[:E], b_in[:E], rows_c[0], rows_G[0], syms)
    ks = [_f_linear(W_in[E : 2 * E], b_in[E : 2 * E], c, G, syms) for c, G in zip(rows_c, rows_G, strict=True)]
    vs = [_f_linear(W_in[2 * E :], b_in[2 * E :], c, G, syms) for c, G in zip(rows_c, rows_G, strict=True)]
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
    Wo = att.out_proj.weight.detach().double().numpy()
    bo = att.out_proj.bias.detach().double().numpy()
    return _f_linear(Wo, bo, c, G, syms)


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
    act = layers_of(policy.action_net)[0]
    assert act.W is not None and act.b is not None
    o_c, o_G = _f_linear(act.W, act.b, p_c, p_G, syms)
    r = np.abs(o_G).sum(axis=1)
    return _finite_action_box(np.tanh(o_c - r), np.tanh(o_c + r))
