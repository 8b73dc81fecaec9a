"""rta.network_monitor.NetworkMonitor through rta.highway.network_shield.NetworkShield on merge-v0
and roundabout-v0: the shield builds (and refuses the environments it does not model, with the
reason), a full-throttle and a random agent drive 2 seeds x 15 steps each with every decision
recorded, no exception, the ego's centre on the road and every collision counted; a faulting
agent falls back with a reason; every applied AC command's certificate rechecked against the
full prediction."""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest

pytest.importorskip("highway_env")
import rta.highway as rh  # noqa: E402
from reach.errors import InvalidInputError, UnknownOptionError  # noqa: E402
from rta.certify import Certifier  # noqa: E402
from rta.decision import Proposal  # noqa: E402
from rta.highway.network_shield import NetworkShield, network_world_from_env  # noqa: E402
from rta.network_monitor import NetworkDecision, NetworkWorld  # noqa: E402
from rta.spec.network_prediction import predict_on_network  # noqa: E402

ENVS = ("merge-v0", "roundabout-v0")


def _shield(name: str, seed: int, **kw) -> NetworkShield:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        env = rh.make(name, seed=seed)
    sh = NetworkShield(env, **kw)
    sh.reset(seed=seed)
    return sh


def _recheck(sh: NetworkShield, dec: NetworkDecision) -> None:
    """The AC's certificate again, from scratch: the flowpipe from the decision's world with the
    certificate's backup, against every vehicle's full prediction (no discs)."""
    mon, c = sh.monitor, dec.ac_certificate
    assert c is not None and c.first is not None
    w = dec.world
    fp = Certifier(params=mon.params, backup=c.backup, substeps=mon.substeps).recovery_flowpipe_from(
        mon.ego_set(w), c.first)
    assert np.allclose(fp.final_set.center, c.flowpipe.final_set.center)
    times = np.asarray(c.times)
    pred = predict_on_network(w.others, mon.road, mon.bounds, times)
    v = mon.spec.check(fp, w.others, pred, standing_tail=True, obstacles=w.obstacles, prediction_times=times)
    assert v.ok, v.describe()
    assert float(fp.final_set.interval_hull().upper[3]) <= 1e-3  # the backup stands at the end


def _run(name: str, seed: int, agent: str, steps: int = 15) -> dict:
    sh = _shield(name, seed)
    rng = np.random.default_rng(seed)
    road = sh.monitor.road
    ego = sh.env.unwrapped.vehicle
    out = {"decisions": 0, "ac": 0, "collisions": 0, "moving_collisions": 0, "off_road": 0, "uncertified": 0}
    from shapely.geometry import Point
    for _ in range(steps):
        action = np.array([1.0, 0.0]) if agent == "throttle" else rng.uniform(-1.0, 1.0, 2)
        moving = abs(float(ego.speed)) > 1e-6
        _, _, term, trunc, info = sh.step(action)
        r = info["rta"]
        dec = sh.last_decision
        assert dec is not None and dec is sh.monitor.history[-1]
        assert r["source"] in ("ac", "backup") and r["reason"] and r["decision_ms"] > 0
        assert isinstance(r["premise_reports"], list) and isinstance(r["decision_premise_reports"], list)
        out["decisions"] += 1
        if r["source"] == "ac":
            out["ac"] += 1
            assert dec.certified and dec.guarantee in ("holds", "outside")
            _recheck(sh, dec)
        out["uncertified"] += not dec.certified
        out["off_road"] += not road.drivable_outer.contains(Point(float(ego.position[0]), float(ego.position[1])))
        if ego.crashed:
            out["collisions"] += 1
            out["moving_collisions"] += moving
        if term or trunc or ego.crashed:
            break
    assert len(sh.monitor.history) == out["decisions"]
    sh.close()
    return out


@pytest.mark.parametrize("name", ENVS)
@pytest.mark.parametrize("agent", ["throttle", "random"])
def test_agents_drive_through_the_shield(name, agent) -> None:
    totals: dict[str, int] = {}
    for seed in (0, 1):
        got = _run(name, seed, agent)
        for k, v in got.items():
            totals[k] = totals.get(k, 0) + v
    print(f"\n{name} {agent}: {totals}")
    assert totals["decisions"] > 0
    assert totals["off_road"] == 0
    # a collision with the ego moving would be the ego's under any rule; a certified run has none
    assert totals["moving_collisions"] == 0, totals


def test_a_faulting_agent_falls_back_with_a_reason() -> None:
    sh = _shield("merge-v0", 0)
    _, _, _, _, info = sh.step(np.array([np.nan, 0.0]))
    assert info["rta"]["source"] == "backup" and "non-finite" in info["rta"]["reason"]
    assert info["rta"]["ac_fault"]
    _, _, _, _, info = sh.step(np.array([3.0, 0.0]))
    assert info["rta"]["source"] == "backup" and "outside the action space" in info["rta"]["reason"]

    class Raises:
        def command(self, world):
            raise RuntimeError("boom")

    class NaN:
        def command(self, world):
            return (math.nan, 0.0)

    for ac, want in ((Raises(), "AC raised RuntimeError: boom"), (NaN(), "non-finite")):
        sh = _shield("roundabout-v0", 0, advanced=ac)
        _, _, _, _, info = sh.step(None)
        assert info["rta"]["source"] == "backup" and want in info["rta"]["reason"], info["rta"]["reason"]
        sh.close()
    with pytest.raises(InvalidInputError, match="expected a NetworkWorld"):
        sh.monitor.decide("a world")
    w = network_world_from_env(sh.env)
    assert isinstance(w, NetworkWorld)
    dec = sh.monitor.decide(w, Proposal(None, "agent said nothing"))
    assert dec.source == "backup" and "agent said nothing" in dec.reason


@pytest.mark.parametrize("name, match", [("intersection-v0", "priority rule"), ("racetrack-v0", "not measured"),
                                         ("u-turn-v0", "not measured"), ("highway-v0", "SimplexShield"),
                                         ("merge-v1", "connected_lanes")])
def test_refuses_what_it_does_not_model(name, match) -> None:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        env = rh.make(name, seed=0)
    with pytest.raises((UnknownOptionError, InvalidInputError), match=match) as e:
        NetworkShield(env)
    assert "\n" not in str(e.value)
    env.close()


def test_refuses_meta_actions() -> None:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        env = rh.make("merge-v0", action="meta", seed=0)
    with pytest.raises(InvalidInputError, match="ContinuousAction"):
        NetworkShield(env)
