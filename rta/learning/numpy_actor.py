"""The attention PPO's deterministic actor in numpy, for inference in the monitor.

The same network as :mod:`rta.learning.network` (the torch module stays the one that trains,
and the one the set-valued bounds read): the ego's and the present others' two-layer ReLU MLPs,
multi-head attention with the ego's embedding as the only query (the absent vehicles masked out,
so they are left out here), ``[ego embedding, attention output]`` through the actor's ReLU MLP
and the action layer, then ``tanh``. The weights are read once from the torch module (itself
loaded weights-only): no code is unpickled. Computed in float64 from the float32 weights and
observation, the action returned as float32 rounded, as the torch forward returns it; the two
agree within 1e-6 (``tests/rta/test_numpy_actor.py``), not to the bit (float32 BLAS sums in
an order of its own).
"""

from __future__ import annotations

from typing import Any

import numpy as np

__all__ = ["NumpyActor"]


class NumpyActor:
    """``actor(obs) -> action``: ``obs`` of shape ``(1 + N, F)`` (:func:`rta.learning.obs.observe`),
    the action of shape ``(2,)`` in [-1, 1] (float64 holding float32 values).

    Build with :meth:`from_policy` (an :class:`~rta.learning.network.AttentionPolicy`).
    ``source``: the torch parameters read, with their in-place version counters at the read
    (:meth:`stale`: whether the module's weights changed since).
    """

    def __init__(self, weights: dict[str, np.ndarray], heads: int, source: tuple[Any, ...] = ()) -> None:
        self.heads = heads
        self._w = weights
        self._source = source
        self._versions = tuple(int(p._version) for p in source)
        w = weights
        self.embed = int(w["ego0.W"].shape[0])
        if self.embed % heads:
            raise ValueError(f"NumpyActor: embedding {self.embed} is not a multiple of {heads} heads")
        self.head_dim = self.embed // heads
        self.scale = 1.0 / np.sqrt(float(self.head_dim))
        # each MLP's (W.T, b) in order, and the attention's input projection split into its
        # query and key-value parts (contiguous copies of the slices: the same products)
        self._layers = {name: self._read_layers(name) for name in ("ego", "oth", "pi")}
        E = self.embed
        if "in.WT" in w:
            self._wq = np.ascontiguousarray(w["in.WT"][:, :E])
            self._wkv = np.ascontiguousarray(w["in.WT"][:, E:])
            self._bq, self._bkv = w["in.b"][:E].copy(), w["in.b"][E:].copy()

    @classmethod
    def from_policy(cls, policy: Any) -> NumpyActor:
        """The actor of an attention policy: its (the actor's) features extractor, actor MLP and
        action layer, as float64 arrays."""
        import torch
        from torch import nn

        fe = policy.pi_features_extractor
        att = fe.attention
        if not (att.batch_first and att._qkv_same_embed_dim and att.in_proj_bias is not None
                and att.bias_k is None and att.bias_v is None and not att.add_zero_attn):
            raise ValueError("NumpyActor: expected the attention of rta.learning.network (packed, batch first, biased)")
        pi = [m for m in policy.mlp_extractor.policy_net]
        act = policy.action_net
        if not (isinstance(act, nn.Sequential) and len(act) == 2 and isinstance(act[0], nn.Linear)
                and isinstance(act[1], nn.Tanh)):
            raise ValueError("NumpyActor: expected the action layer Linear then Tanh (rta.learning.network)")
        layers: dict[str, Any] = {}
        for name, seq in (("ego", fe.ego_mlp), ("oth", fe.others_mlp), ("pi", nn.Sequential(*pi))):
            lin = [m for m in seq if isinstance(m, nn.Linear)]
            acts = [m for m in seq if not isinstance(m, nn.Linear)]
            if not all(isinstance(a, nn.ReLU) for a in acts) or len(acts) != len(lin) or \
                    [type(m) for m in seq] != [nn.Linear, nn.ReLU] * len(lin):
                raise ValueError(f"NumpyActor: expected Linear-ReLU pairs in {name}, got {seq}")
            for n, m in enumerate(lin):
                layers[f"{name}{n}.W"], layers[f"{name}{n}.b"] = m.weight, m.bias
        layers["in.W"], layers["in.b"] = att.in_proj_weight, att.in_proj_bias
        layers["out.W"], layers["out.b"] = att.out_proj.weight, att.out_proj.bias
        layers["act.W"], layers["act.b"] = act[0].weight, act[0].bias
        with torch.no_grad():
            weights = {k: v.detach().cpu().numpy().astype(np.float64) for k, v in layers.items()}
        # the matrices transposed once (x @ W.T), contiguous
        for k in list(weights):
            if k.endswith(".W"):
                weights[k + "T"] = np.ascontiguousarray(weights[k].T)
        return cls(weights, int(att.num_heads), tuple(layers.values()))

    def stale(self) -> bool:
        """Whether a parameter read was changed in place since (a training step, ``load_state_dict``)."""
        return any(int(p._version) != v for p, v in zip(self._source, self._versions, strict=True))

    def _read_layers(self, name: str) -> list[tuple[np.ndarray, np.ndarray]]:
        w = self._w
        out = []
        while f"{name}{len(out)}.WT" in w:
            out.append((w[f"{name}{len(out)}.WT"], w[f"{name}{len(out)}.b"]))
        return out

    def _mlp(self, name: str, x: np.ndarray) -> np.ndarray:
        for wt, b in self._layers[name]:
            x = x @ wt
            x += b
            np.maximum(x, 0.0, out=x)  # (in place: the same floats)
        return x

    def features(self, obs: np.ndarray) -> np.ndarray:
        """The features ``[ego embedding, attention output]``, shape ``(2 E,)``."""
        w = self._w
        obs = np.asarray(obs, dtype=np.float32).astype(np.float64)
        e = self._mlp("ego", obs[:1])  # (1, E)
        others = obs[1:]
        present = others[:, 0] > 0.5
        o = self._mlp("oth", others[present])  # (P, E): the absent rows are masked out
        kv = np.concatenate([e, o], axis=0)  # (1 + P, E)
        E, H, D = self.embed, self.heads, self.head_dim
        q = e[0] @ self._wq + self._bq  # (E,)
        kvp = kv @ self._wkv + self._bkv  # (1 + P, 2E)
        k, v = kvp[:, :E], kvp[:, E:]
        qh = q.reshape(H, D)
        kh = k.reshape(-1, H, D)
        vh = v.reshape(-1, H, D)
        s = np.einsum("hd,nhd->hn", qh, kh) * self.scale  # (H, 1 + P)
        s = np.exp(s - s.max(axis=1, keepdims=True))
        a = s / s.sum(axis=1, keepdims=True)
        att = np.einsum("hn,nhd->hd", a, vh).reshape(E)
        out = att @ w["out.WT"] + w["out.b"]
        return np.concatenate([e[0], out])

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        w = self._w
        h = self._mlp("pi", self.features(obs)[None])
        a = np.tanh(h[0] @ w["act.WT"] + w["act.b"])
        return a.astype(np.float32).astype(np.float64)
