"""The attention network: shapes, masking of absent vehicles, weights-only loading."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from reach.errors import InvalidInputError
from rta.highway.adapter import world_from_env
from rta.learning.controller import AttentionPPO
from rta.learning.obs import OBS_SHAPE, observe
from rta.world import VehicleState, WorldState


@pytest.fixture(scope="module")
def ppo() -> AttentionPPO:
    torch.manual_seed(0)
    return AttentionPPO(AttentionPPO.build_policy())


def test_observation_shape_and_rows() -> None:
    w = WorldState(VehicleState(0, 0, 0, 20), (VehicleState(-10, 4, 0, 15), VehicleState(30, 0, 0, 15)))
    obs = observe(w)
    assert obs.shape == OBS_SHAPE and obs.dtype == np.float32
    assert obs[0, 0] == 1 and obs[1, 0] == 1 and obs[2, 0] == 1 and not obs[3:].any()
    assert obs[1, 1] == pytest.approx(-0.1)  # the nearest first: the one behind


def test_absent_vehicle_changes_nothing(ppo: AttentionPPO) -> None:
    w = WorldState(VehicleState(0, 0, 0, 20), (VehicleState(20, 0, 0, 15),))
    obs = torch.as_tensor(observe(w)[None])
    garbage = obs.clone()
    garbage[0, 3, 1:] = torch.tensor([0.3, -0.2, 0.5, 0.1, 0.9, 0.1])  # presence stays 0
    f = ppo.policy.extract_features(obs, ppo.policy.features_extractor)
    g = ppo.policy.extract_features(garbage, ppo.policy.features_extractor)
    assert torch.allclose(f, g, atol=1e-6)
    present = obs.clone()
    present[0, 3] = torch.tensor([1.0, 0.3, -0.2, 0.5, 0.1, 0.9, 0.1])
    h = ppo.policy.extract_features(present, ppo.policy.features_extractor)
    assert not torch.allclose(f, h, atol=1e-6)


def test_features_and_actions_shapes(ppo: AttentionPPO) -> None:
    obs = torch.zeros((5, *OBS_SHAPE))
    obs[:, 0, 0] = 1.0
    f = ppo.policy.extract_features(obs, ppo.policy.features_extractor)
    assert f.shape == (5, 256)
    a, _, _ = ppo.policy(obs, deterministic=True)
    assert a.shape == (5, 2) and torch.all(a.abs() <= 1.0)


@pytest.mark.parametrize("loader", ["load_shield", "load_default"])
def test_the_action_is_sb3s_deterministic_action(loader: str) -> None:
    """``normalized_action`` runs the actor alone (numpy, ``rta.learning.numpy_actor``): SB3's
    whole forward pass (actor, critic, distribution) with ``deterministic=True`` within 1e-6 (its
    float32 sums run in BLAS's order), and the torch path (``normalized_action_torch``) its very
    floats, on traffic drawn at random."""
    ctrl = getattr(AttentionPPO, loader)()
    rng = np.random.default_rng(3)
    for _ in range(25):
        n = int(rng.integers(0, 8))
        others = tuple(
            VehicleState(
                float(rng.uniform(-60, 90)),
                4.0 * int(rng.integers(0, 3)) + float(rng.normal(0, 0.5)),
                float(rng.normal(0, 0.05)),
                float(rng.uniform(0, 25)),
            )
            for _ in range(n)
        )
        w = WorldState(
            VehicleState(0.0, float(rng.uniform(0, 8)), float(rng.normal(0, 0.1)), float(rng.uniform(0, 20))), others
        )
        with torch.no_grad():
            full, _, _ = ctrl.policy(torch.as_tensor(observe(w, ctrl.target_lane)[None]), deterministic=True)
        sb3 = np.asarray(full[0].numpy(), dtype=np.float64)
        assert np.array_equal(ctrl.normalized_action_torch(w), sb3)
        assert np.max(np.abs(ctrl.normalized_action(w) - sb3)) <= 1e-6


def test_weights_only_round_trip(tmp_path, ppo: AttentionPPO) -> None:
    torch.save(ppo.policy.state_dict(), tmp_path / "policy.pt")
    loaded = AttentionPPO.load(tmp_path / "policy.pt")
    w = WorldState(VehicleState(0, 0, 0.05, 18), (VehicleState(25, 4, 0, 15),))
    assert np.allclose(loaded.command(w), ppo.command(w))
    # a file with pickled code is refused by the weights-only loader
    class Evil:
        def __reduce__(self):
            return (print, ("executed",))

    torch.save({"x": Evil()}, tmp_path / "evil.pt")
    with pytest.raises(InvalidInputError, match="not a weights-only state_dict") as info:
        AttentionPPO.load(tmp_path / "evil.pt")
    assert "UnpicklingError" in str(info.value)  # refused by torch's weights-only unpickler


@pytest.mark.parametrize(
    "position_m,heading_rad,speed_mps", [(1e-6, 1e-7, 1e-6), (1e-3, 1e-4, 1e-3), (0.05, 0.005, 0.05)]
)
@pytest.mark.parametrize("method", ["ibp", "deepz", "deept"])
def test_command_set_contains_sampled_commands(
    ppo: AttentionPPO, position_m: float, heading_rad: float, speed_mps: float, method: str
) -> None:
    from rta.highway import make_env
    from rta.learning.bounds import command_bounds
    from rta.world import WorldSet

    w = world_from_env(make_env(1.5, seed=3))
    ws = WorldSet.around(w, position_m=position_m, heading_rad=heading_rad, speed_mps=speed_mps)
    box = command_bounds(ppo, ws, method)
    rng = np.random.default_rng(0)
    cmds = [ppo.command(ws.sample(rng)) for _ in range(1000)]
    cmds += [ppo.command(w)]
    assert all(box.contains_point(c, tol=1e-9) for c in cmds)


def test_command_set_is_not_vacuous_for_tiny_sets(ppo: AttentionPPO) -> None:
    from rta.highway import make_env
    from rta.learning.bounds import command_bounds
    from rta.world import WorldSet

    w = world_from_env(make_env(1.5, seed=3))
    box = ppo.command_set(WorldSet.around(w, position_m=1e-4))
    assert np.all(box.upper - box.lower < 0.5 * (ppo.limits.box().upper - ppo.limits.box().lower))
    ws = WorldSet.around(w, position_m=0.01)
    ibp, dz = command_bounds(ppo, ws, "ibp"), command_bounds(ppo, ws, "deepz")
    assert np.all(dz.upper - dz.lower < 0.1 * (ibp.upper - ibp.lower))  # DeepZ is far tighter


@pytest.mark.parametrize("method", ["ibp", "deepz", "deept"])
def test_command_set_covers_float32_rounding(ppo: AttentionPPO, method: str) -> None:
    """A zero-width world set: the network's own (float32) command lies in the bound, exactly."""
    from rta.highway import make_env
    from rta.learning.bounds import command_bounds
    from rta.world import WorldSet

    for seed in (3, 4):
        w = world_from_env(make_env(1.5, seed=seed))
        box = command_bounds(ppo, WorldSet.around(w), method)
        assert box.contains_point(ppo.command(w), tol=0.0)


def test_fine_tuning_trains_the_critic_alone_first(tmp_path, monkeypatch) -> None:
    """``train_ppo(init_from=...)``: during the critic warm-up only the critic's layers move
    (the actor and the shared attention features keep the source checkpoint's weights)."""
    import torch

    from rta.learning import train as tr
    from rta.learning.controller import DEFAULT_WEIGHTS

    src = tmp_path / "src"
    src.mkdir()
    (src / "policy.pt").write_bytes(DEFAULT_WEIGHTS.read_bytes())
    monkeypatch.setitem(tr.FINE_TUNE, "critic_warmup_steps", 256)
    meta = tr.train_ppo(256, 0, tmp_path / "out", n_envs=1, checkpoint_every=256, progress=False, init_from=src)
    assert meta["init_from"]["path"] == str(src) and meta["timesteps"] >= 256
    before = torch.load(src / "policy.pt", weights_only=True)
    after = torch.load(tmp_path / "out" / "policy.pt", weights_only=True)
    moved = {k for k in before if not torch.equal(before[k], after[k])}
    assert moved and all(k.startswith(("value_net.", "mlp_extractor.value_net.")) for k in moved), moved


def test_deept_canary_without_the_attention_dependence_is_caught(monkeypatch) -> None:
    """The same sampling that passes the sound bound catches a variant that drops how the
    attention output depends on the world set (its centre kept, its generators zeroed)."""
    import rta.learning.bounds as bnd
    import rta.learning.bounds_deept as deept
    from rta.highway import make_env
    from rta.world import WorldSet

    ppo = AttentionPPO.load_default()
    orig = deept._f_attention

    def centre_only(att, rc, rg, syms):  # type: ignore[no-untyped-def]
        c, G = orig(att, rc, rg, syms)
        return c, 0.0 * G

    w = world_from_env(make_env(1.5, seed=3))
    ws = WorldSet.around(w, position_m=0.05, heading_rad=0.005, speed_mps=0.05)
    rng = np.random.default_rng(0)
    cmds = [ppo.command(ws.sample(rng)) for _ in range(300)]
    sound = bnd.command_bounds(ppo, ws, "deept")
    assert all(sound.contains_point(c, tol=1e-9) for c in cmds)
    monkeypatch.setattr(deept, "_f_attention", centre_only)
    broken = bnd.command_bounds(ppo, ws, "deept")
    assert sum(not broken.contains_point(c, tol=1e-9) for c in cmds) > 0


def test_deept_is_tight_for_small_sets() -> None:
    """±0.1 m of position error: the steering bound is at most 1.5 times the sampled spread
    (the issue's tightness target), and far tighter than DeepZ's."""
    from rta.highway import make_env
    from rta.learning.bounds import command_bounds
    from rta.world import WorldSet

    ppo = AttentionPPO.load_default()
    env = make_env(1.5, seed=0)
    for _ in range(6):
        env.step(np.zeros(2))
    ws = WorldSet.around(world_from_env(env), position_m=0.1)
    rng = np.random.default_rng(0)
    cmds = np.array([ppo.command(ws.sample(rng)) for _ in range(1000)])
    b = command_bounds(ppo, ws, "deept")
    spread = cmds.max(axis=0) - cmds.min(axis=0)
    assert (b.upper[1] - b.lower[1]) <= 1.5 * spread[1] + 1e-6
    dz = command_bounds(ppo, ws, "deepz")
    assert (b.upper - b.lower)[1] < 0.2 * (dz.upper - dz.lower)[1]


@pytest.mark.parametrize(
    "loader,name", [("load_default", "ppo"), ("load_fast", "ppo-fast"), ("load_shield", "ppo-shield")]
)
def test_shipped_policies_load_and_are_bounded(loader: str, name: str) -> None:
    """Every shipped policy loads weights-only, drive inside the actuator box, and their DeepZ
    command bound holds every sampled command of a small world set."""
    from rta.highway import make_env
    from rta.learning.bounds import command_bounds
    from rta.world import WorldSet

    ppo = getattr(AttentionPPO, loader)()
    assert ppo.name == name and ppo.weights_path is not None and ppo.weights_path.exists()
    w = world_from_env(make_env(1.5, seed=5))
    assert ppo.limits.box().contains_point(ppo.command(w), tol=1e-9)
    ws = WorldSet.around(w, position_m=0.05, heading_rad=0.005, speed_mps=0.05)
    box = command_bounds(ppo, ws, "deepz")
    rng = np.random.default_rng(1)
    assert all(box.contains_point(ppo.command(ws.sample(rng)), tol=1e-9) for _ in range(1000))


def test_the_two_shipped_policies_differ() -> None:
    from rta.highway import make_env

    w = world_from_env(make_env(1.5, seed=5))
    assert not np.allclose(AttentionPPO.load_default().command(w), AttentionPPO.load_fast().command(w))
