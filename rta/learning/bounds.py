"""A sound set-valued bound of the attention PPO's command over a set of world states.

Four tiers, each sound by construction (each step encloses its exact image):

* ``ibp``: interval bound propagation, layer by layer, in centre-radius form — the
  observation's interval map (which vehicles are among the ``N`` nearest may change over the
  set: such a vehicle is *possibly present*), the two MLPs, attention as the hull of convex
  combinations under the softmax weights' bounds, the actor MLP, the action layer and the
  monotone ``tanh`` (:mod:`rta.learning.bounds_ibp`, with the pieces every tier shares);
* ``deepz``: zonotopes through the MLPs, the attention scores on them
  (:mod:`rta.learning.bounds_deepz`);
* ``deept``: affine forms through the whole network, attention and softmax included
  (:mod:`rta.learning.bounds_deept`);
* ``both``: the intersection of ``ibp`` and ``deepz``.

then ContinuousAction's clip and affine map to (accel_mps2, steering_rad). This module
combines them (:func:`command_bounds`) and keeps the tiers' names importable from here.
Tightness is measured against sampling in ``benchmarks/`` and the tests.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from reach import Interval
from rta.learning.bounds_deept import _f_attention as _f_attention
from rta.learning.bounds_deept import _observation_forms as _observation_forms
from rta.learning.bounds_deept import _softmax_hessian_abs as _softmax_hessian_abs
from rta.learning.bounds_deept import policy_action_bounds_deept
from rta.learning.bounds_deepz import attention_bounds_zonotope, policy_action_bounds_deepz
from rta.learning.bounds_ibp import _F32 as _F32
from rta.learning.bounds_ibp import Box as Box
from rta.learning.bounds_ibp import _affine as _affine
from rta.learning.bounds_ibp import _attention_output as _attention_output
from rta.learning.bounds_ibp import _convex_combination_bounds as _convex_combination_bounds
from rta.learning.bounds_ibp import _finite_action_box as _finite_action_box
from rta.learning.bounds_ibp import _softmax_weight_bounds as _softmax_weight_bounds
from rta.learning.bounds_ibp import attention_bounds, observation_bounds, policy_action_bounds
from rta.learning.obs import N_FEATURES
from rta.world import WorldSet

__all__ = [
    "observation_bounds",
    "policy_action_bounds",
    "command_bounds",
    "attention_bounds",
    "policy_action_bounds_deepz",
    "attention_bounds_zonotope",
    "policy_action_bounds_deept",
    "N_FEATURES",
]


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



def __getattr__(name: str) -> Any:
    """The tiers' other names (before the split they lived here): looked up in the tier modules."""
    from rta.learning import bounds_deept, bounds_deepz, bounds_ibp

    for mod in (bounds_ibp, bounds_deepz, bounds_deept):
        if name in vars(mod):
            return vars(mod)[name]
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
