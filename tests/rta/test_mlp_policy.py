"""A user's MLP policy as a controller: its command_set (CROWN over a declared observation)
and its correlated input set contain every sampled command; weights-only checkpoints; the
registry and the monitor take it by its file name."""

from __future__ import annotations

import json

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

pytest.importorskip("torch")

from reach import Interval, Zonotope  # noqa: E402
from reach.errors import InvalidInputError  # noqa: E402
from rta.learning.mlp_policy import FEATURES, MLPPolicy, Observation  # noqa: E402
from rta.testing import world_states  # noqa: E402
from rta.world import WorldSet  # noqa: E402


def _policy(seed: int, activation: str = "tanh", features: tuple[str, ...] | None = None) -> MLPPolicy:
    import torch

    torch.manual_seed(seed)
    obs = Observation() if features is None else Observation(features, tuple(10.0 for _ in features))
    return MLPPolicy.create([obs.size, 16, 16, 2], activation, obs)


@settings(max_examples=25, deadline=None)
@given(world_states(max_others=5), st.integers(0, 2**10), st.sampled_from(["tanh", "relu", "leaky"]),
       st.sampled_from([0.0, 0.3, 1.5, 2.5]), st.sampled_from([0.0, 0.5]))
def test_the_command_set_contains_every_sampled_command(world, seed, act, pos, spd) -> None:
    """Over a world set with measurement boxes (the leader may change inside it), every
    sampled world's command lies in the bound, for each tier."""
    pol = _policy(seed, act)
    ws = WorldSet.around(world, position_m=pos, heading_rad=0.02 if pos else 0.0, speed_mps=spd)
    rng = np.random.default_rng(seed)
    cmds = np.array([pol.command(ws.sample(rng)) for _ in range(300)] + [pol.command(world)])
    for method in ("ibp", "deepz", "crown"):
        pol.method = method
        box = pol.command_set(ws)
        assert np.all(cmds >= np.asarray(box.lower) - 1e-9) and np.all(cmds <= np.asarray(box.upper) + 1e-9), method
    lo, hi = pol.observation.bounds(ws)
    obs = np.array([pol.observation.observe(ws.sample(rng)) for _ in range(300)])
    assert np.all(obs >= lo - 1e-12) and np.all(obs <= hi + 1e-12)


@settings(max_examples=25, deadline=None)
@given(st.integers(0, 2**10), st.sampled_from([0.02, 0.1, 0.5]))
def test_the_correlated_input_set_contains_each_state_s_command(seed, width) -> None:
    """The input set shares the state's factors: for a state s = c + G e of the box, its
    command lies within the own radius of centre + shared e."""
    pol = _policy(seed, "tanh", ("ego_x_m", "ego_y_m", "ego_heading_rad", "ego_speed_mps"))
    from rta.world import VehicleState, WorldState

    world = WorldState(VehicleState(8.0, 7.0, -2.094, 2.0), ())
    S = Interval([8.0 - width, 7.0 - width, -2.094 - width / 10, 2.0 - width / 10],
                 [8.0 + width, 7.0 + width, -2.094 + width / 10, 2.0 + width / 10])
    ws = WorldSet(world, S, ())
    Z = Zonotope(np.asarray(S.center), np.diag(np.asarray(S.radius)))
    cis = pol.input_set(Z, ws)
    if isinstance(cis, Interval):
        pytest.skip("the output may be clipped over this box: the plain bound is used")
    z = cis.set
    shared, own = z.generators[:, : cis.shared], z.generators[:, cis.shared:]
    rng = np.random.default_rng(seed)
    for _ in range(400):
        e = rng.uniform(-1.0, 1.0, size=4)
        s = np.asarray(S.center) + np.asarray(S.radius) * e
        cmd = np.array(pol.command(WorldState(VehicleState(*s), ())))
        resid = cmd - (z.center + shared @ e)
        assert np.all(np.abs(resid) <= np.abs(own).sum(axis=1) + 1e-9), (resid, np.abs(own).sum(axis=1))
    box = pol.command_set(ws)  # the correlated set is no wider than the box
    hull = z.interval_hull()
    assert np.all(
        np.asarray(hull.upper) - np.asarray(hull.lower) <= np.asarray(box.upper) - np.asarray(box.lower) + 1e-6
    )


def test_checkpoints_are_weights_only_and_bad_files_are_typed_errors(tmp_path) -> None:
    from rta.registry import controller_from_spec, make, spec_from_name

    pol = _policy(3)
    p = pol.save(tmp_path / "policy.pt")
    back = MLPPolicy.load(p)
    from rta.world import VehicleState, WorldState

    w = WorldState(VehicleState(0.0, 4.0, 0.0, 15.0, lane=1), (VehicleState(30.0, 4.0, 0.0, 12.0, lane=1),))
    assert back.command(w) == pytest.approx(pol.command(w))
    spec = spec_from_name(str(p))
    assert spec == {"kind": "mlp", "weights": str(p)}
    assert controller_from_spec(spec).command(w) == pytest.approx(pol.command(w))
    assert make(f"simplex/{p}", horizon_periods=1) is not None
    (tmp_path / "other.pt").write_bytes(p.read_bytes())
    with pytest.raises(InvalidInputError, match="beside the weights"):
        MLPPolicy.load(tmp_path / "other.pt")
    meta = json.loads((tmp_path / "policy.pt.json").read_text())
    meta["sizes"] = [5, 8, 2]
    (tmp_path / "other.pt.json").write_text(json.dumps(meta))
    with pytest.raises(InvalidInputError, match="do not fit"):
        MLPPolicy.load(tmp_path / "other.pt")
    (tmp_path / "other.pt.json").write_text("{not json")
    with pytest.raises(InvalidInputError, match="not an MLP policy"):
        MLPPolicy.load(tmp_path / "other.pt")
    with pytest.raises(InvalidInputError, match="features among"):
        Observation(("speed",), (1.0,))
    with pytest.raises(InvalidInputError, match="2 actions"):
        MLPPolicy.create([5, 8, 3])
    assert set(FEATURES) >= set(Observation().features)


def test_the_monitor_runs_an_mlp_policy_at_k_2_through_its_bound() -> None:
    """The monitor's k-period check reads the policy's correlated input set."""
    from rta.controllers import OrcaDrive
    from rta.monitor import RuntimeMonitor
    from rta.world import VehicleState, WorldState

    mon = RuntimeMonitor(_policy(5), OrcaDrive(), horizon_periods=2)
    w = WorldState(VehicleState(0.0, 4.0, 0.0, 15.0, lane=1), (VehicleState(60.0, 4.0, 0.0, 15.0, lane=1),))
    d = mon.decide(w)
    assert d.ac_fault is None and "command_set failed" not in d.reason, d.reason
