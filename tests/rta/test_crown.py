"""Sound bounds of a user's torch network (rta.learning.crown): every tier against dense
sampling on hypothesis-drawn networks and boxes, CROWN's linear bounds at every sample, typed
errors for unsupported layers and bad boxes."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

torch = pytest.importorskip("torch")
nn = torch.nn

from reach.errors import InvalidInputError  # noqa: E402
from rta.learning import crown as cr  # noqa: E402

ACTS = {"relu": nn.ReLU, "tanh": nn.Tanh, "sigmoid": nn.Sigmoid, "leaky": lambda: nn.LeakyReLU(0.1),
        "clip": lambda: nn.Hardtanh(-0.5, 0.5), "identity": nn.Identity}


@st.composite
def networks_and_boxes(draw):
    n_in = draw(st.integers(1, 5))
    widths = draw(st.lists(st.integers(1, 12), min_size=1, max_size=3))
    n_out = draw(st.integers(1, 3))
    acts = draw(st.lists(st.sampled_from(sorted(ACTS)), min_size=len(widths), max_size=len(widths)))
    final = draw(st.sampled_from(["none", "tanh", "clip"]))
    torch.manual_seed(draw(st.integers(0, 2**16)))
    scale = draw(st.sampled_from([0.3, 1.0, 3.0]))
    mods: list = []
    d = n_in
    for w, a in zip(widths, acts, strict=True):
        lin = nn.Linear(d, w)
        with torch.no_grad():
            lin.weight.mul_(scale)
            lin.bias.mul_(scale)
        mods += [lin, ACTS[a]()]
        d = w
    mods.append(nn.Linear(d, n_out))
    if final == "tanh":
        mods.append(nn.Tanh())
    elif final == "clip":
        mods.append(nn.Hardtanh(-1.0, 1.0))
    c = np.array(draw(st.lists(st.floats(-2.0, 2.0), min_size=n_in, max_size=n_in)))
    r = np.array(draw(st.lists(st.sampled_from([0.0, 0.01, 0.1, 0.5, 1.5]), min_size=n_in, max_size=n_in)))
    return nn.Sequential(*mods), c - r, c + r


def _samples(lo: np.ndarray, hi: np.ndarray, n: int = 1500, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    pts = [rng.uniform(lo, hi, size=(n, lo.shape[0]))]
    if lo.shape[0] <= 6:
        pts.append(np.array(list(itertools.product(*zip(lo, hi, strict=True)))))
    return np.vstack(pts)


@settings(max_examples=40, deadline=None)
@given(networks_and_boxes())
def test_every_tier_contains_the_sampled_outputs(nb) -> None:
    net, lo, hi = nb
    X = _samples(lo, hi)
    with torch.no_grad():
        Y = net(torch.as_tensor(X, dtype=torch.float32)).double().numpy()
    layers = cr.layers_of(net)
    for method in cr.METHODS:
        a, b = cr.bound(layers, lo, hi, method)
        assert np.all(Y >= a - 1e-9) and np.all(Y <= b + 1e-9), (method, Y.min(0), a, Y.max(0), b)
    lb = cr.crown(layers, lo, hi)
    tol = 1e-4 * (1 + np.abs(Y))
    assert np.all(X @ lb.A_l.T + lb.c_l <= Y + tol) and np.all(X @ lb.A_u.T + lb.c_u >= Y - tol)


def test_crown_is_tighter_than_ibp_on_a_policy_sized_network() -> None:
    """4-32-32-2 with each activation: CROWN's widths are below IBP's (measured: auto_LiRPA's
    CROWN 0.65 / IBP 2.3 on a ReLU net of this size)."""
    torch.manual_seed(0)
    lo, hi = np.array([-0.5, -0.3, 0.0, -1.0]), np.array([0.5, 0.3, 0.4, 1.0])
    for act in ("relu", "tanh", "sigmoid", "leaky"):
        net = nn.Sequential(nn.Linear(4, 32), ACTS[act](), nn.Linear(32, 32), ACTS[act](), nn.Linear(32, 2))
        layers = cr.layers_of(net)
        w = {m: float(np.mean(np.subtract(*cr.bound(layers, lo, hi, m)[::-1]))) for m in cr.METHODS}
        assert w["crown"] < w["deepz"] <= w["ibp"] * 1.0001 and w["crown"] < 0.6 * w["ibp"], (act, w)


def test_unsupported_layers_and_bad_boxes_are_typed_errors() -> None:
    with pytest.raises(InvalidInputError, match="Softplus"):
        cr.layers_of(nn.Sequential(nn.Linear(2, 2), nn.Softplus()))
    with pytest.raises(InvalidInputError, match="Linear"):
        cr.layers_of(nn.Sequential(nn.ReLU()))
    layers = cr.layers_of(nn.Sequential(nn.Linear(2, 3), nn.ReLU(), nn.Linear(3, 1)))
    with pytest.raises(InvalidInputError, match="length 2"):
        cr.bound(layers, [0.0], [1.0])
    with pytest.raises(InvalidInputError, match="lower <= upper"):
        cr.bound(layers, [1.0, 0.0], [0.0, 0.0])
    with pytest.raises(InvalidInputError, match="method"):
        cr.bound(layers, [0.0, 0.0], [1.0, 1.0], "alpha")


def test_closed_loop_reach_through_a_network_contains_the_held_control_solutions() -> None:
    """reach_bicycle (continuous time) with each period's input CROWN's correlated set over the
    state set: every exact held-control solution (RK4, fine steps) from the corners and uniform
    starts lies in the set at every period."""
    from reach import BicycleParams, Interval, reach_bicycle

    torch.manual_seed(1)
    net = nn.Sequential(nn.Linear(4, 16), nn.ReLU(), nn.Linear(16, 16), nn.ReLU(), nn.Linear(16, 2))
    with torch.no_grad():
        net[-1].weight.mul_(0.3)
        net[-1].bias.mul_(0.3)
    layers = cr.layers_of(net)
    c0, r0 = np.array([8.0, 7.0, -2.0, 2.0]), np.array([0.1, 0.1, 0.01, 0.01])
    dt, periods = 0.125, 6
    params = BicycleParams(length_m=2.0, width_m=1.0, min_speed_mps=-50.0, max_speed_mps=50.0, accel_min_mps2=-50.0,
                           accel_max_mps2=50.0, steering_max_rad=1.5)
    fp = reach_bicycle(Interval(c0 - r0, c0 + r0), lambda k, S: cr.state_feedback_input(layers, S), periods,
                       policy_period_s=dt, substeps=4, params=params, integration="continuous", order=20.0)
    rng = np.random.default_rng(0)
    x = c0 + r0 * np.vstack([np.array(list(itertools.product(*[[-1.0, 1.0]] * 4))), rng.uniform(-1, 1, (300, 4))])

    def f(x, u):
        b = np.arctan(np.tan(u[:, 1]) / 2.0)
        return np.stack([x[:, 3] * np.cos(x[:, 2] + b), x[:, 3] * np.sin(x[:, 2] + b), x[:, 3] * np.sin(b), u[:, 0]], 1)

    h = dt / 100
    for k in range(periods):
        with torch.no_grad():
            u = net(torch.as_tensor(x, dtype=torch.float32)).double().numpy()
        for _ in range(100):
            k1 = f(x, u)
            k2 = f(x + 0.5 * h * k1, u)
            k3 = f(x + 0.5 * h * k2, u)
            x = x + h / 6.0 * (k1 + 2 * k2 + 2 * k3 + f(x + h * k3, u))
        box = fp.step_sets[(k + 1) * 4].interval_hull()
        assert np.all(x >= np.asarray(box.lower) - 1e-9) and np.all(x <= np.asarray(box.upper) + 1e-9), k
    ratio = (np.asarray(box.upper) - np.asarray(box.lower)) / (x.max(0) - x.min(0))
    assert np.all(ratio < 1.2), ratio  # measured 1.00-1.03 on immrax's benchmark (docs/neural_bounds.md)


def test_layers_are_read_once_and_again_when_a_weight_changes() -> None:
    """``layers_of`` keeps a module's float64 layers while its weights are unchanged (read-only
    arrays), and reads them again after an in-place update (an optimizer's step) or a new
    parameter."""
    import torch

    from rta.learning.crown import layers_of

    m = torch.nn.Sequential(torch.nn.Linear(3, 4), torch.nn.ReLU(), torch.nn.Linear(4, 2))
    a = layers_of(m)
    assert layers_of(m)[0].W is a[0].W  # the same arrays: read once
    with pytest.raises(ValueError):
        a[0].W[0, 0] = 1.0  # read-only
    with torch.no_grad():
        m[0].weight.add_(1.0)
    b = layers_of(m)
    assert np.array_equal(b[0].W, m[0].weight.detach().double().numpy()) and not np.array_equal(b[0].W, a[0].W)
    m[2].bias = torch.nn.Parameter(torch.zeros(2))
    assert np.array_equal(layers_of(m)[2].b, np.zeros(2))
    torch.optim.SGD(m.parameters(), lr=0.1).zero_grad()
    m(torch.ones(1, 3)).sum().backward()
    torch.optim.SGD(m.parameters(), lr=0.1).step()
    assert np.array_equal(layers_of(m)[0].W, m[0].weight.detach().double().numpy())
