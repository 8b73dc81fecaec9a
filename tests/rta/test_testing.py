"""The public strategies and trace tools of rta.testing: validation, round trips, and
disturbances that stay inside the assumption model."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest
from hypothesis import given, settings

from reach.errors import InvalidInputError
from rta.highway import make_env
from rta.spec import Assumptions
from rta.testing import (
    BangBang,
    Disturbance,
    NoisyController,
    Trace,
    advanced_controller_specs,
    controller_from_spec,
    controller_spec,
    disturbances,
    run_trace,
    traffic_scenarios,
)
from rta.world import VehicleState, WorldSet, WorldState


@settings(max_examples=20, deadline=None)
@given(advanced_controller_specs(include=("constant", "random", "bang-bang", "adversarial", "ppo-noise")))
def test_controller_specs_round_trip(spec) -> None:
    assert controller_spec(controller_from_spec(spec)) == {
        k: (list(v) if isinstance(v, tuple) else v) for k, v in spec.items()
    }


def test_bad_specs_are_typed_errors() -> None:
    with pytest.raises(InvalidInputError, match="unknown kind"):
        controller_from_spec({"kind": "nope"})
    with pytest.raises(InvalidInputError, match="lacks key"):
        controller_from_spec({"kind": "constant"})
    with pytest.raises(InvalidInputError, match="kinds among"):
        advanced_controller_specs(include=("ppo", "bogus")).example()
    with pytest.raises(InvalidInputError, match="expected an rta.Assumptions"):
        disturbances(assumptions="IDM").example()
    with pytest.raises(InvalidInputError, match="kind 'trace'"):
        Trace.from_json('{"kind": "other"}')
    with pytest.raises(InvalidInputError, match="role one of"):
        Trace({"kind": "orca-drive"}, role="co-pilot")
    with pytest.raises(InvalidInputError, match="no first_command with role 'ac'"):
        Trace({"kind": "orca-drive"}, first_command=(0.0, 0.0))
    with pytest.raises(InvalidInputError, match="steps an int >= 1, got 'many'"):
        Trace({"kind": "orca-drive"}, steps="many")


def test_noisy_controller_bound_contains_its_commands() -> None:
    nc = NoisyController(BangBang((5.0, 0.1), (-5.0, -0.1), 1), width=(1.0, 0.05), seed=3)
    world = WorldState(VehicleState(0.0, 4.0, 0.0, 15.0), ())
    box = nc.command_set(WorldSet.around(world))
    for k in range(20):
        a, s = nc.command(WorldState(world.ego, (), time_s=0.5 * k))
        assert box.contains_point(np.array([a, s]))


def test_trace_json_round_trip() -> None:
    spec = Trace({"kind": "toward-nearest"}, density=2.0, seed=5,
                 disturbance=Disturbance(position_error_m=0.1, brake_rank=1, brake_steps=3), horizon_periods=1, steps=4)
    assert Trace.from_json(spec.to_json()) == spec
    assert spec.replay_command().startswith("simplex-drive replay '{")
    w = WorldState(VehicleState(200.0, 4.0, 0.0, 15.0), ())
    for tr in (
        Trace(
            {"kind": "orca-drive"},
            "guarded",
            world=w.to_dict(),
            steps=3,
            first_command=(1.0, 0.01),
            obligation="PO3",
            violation="t=1.0s: ...",
        ),
        Trace({"kind": "ppo"}, "alone", world=w.to_dict(), lanes=2, steps=2),
    ):
        assert Trace.from_json(tr.to_json()) == tr


def test_the_earlier_trace_formats_still_load() -> None:
    """``simplex-trace`` (property tests) and ``controller-trace`` (counterexamples) files
    written before the one format load as the same trace."""
    old = {"kind": "simplex-trace", "density": 2.0, "seed": 5, "advanced": {"kind": "toward-nearest"},
           "disturbance": {"brake_rank": 1}, "horizon_periods": 1, "decisions": 4, "monitored": False}
    assert Trace.from_dict(old) == Trace(
        {"kind": "toward-nearest"}, "alone", 2.0, 5, disturbance=Disturbance(brake_rank=1), horizon_periods=1, steps=4
    )
    w = WorldState(VehicleState(200.0, 4.0, 0.0, 15.0), ()).to_dict()
    old = {
        "kind": "controller-trace",
        "world": w,
        "controller": {"kind": "orca-drive"},
        "guarded": True,
        "disturbance": {},
        "steps": 24,
        "obligation": "PO3",
        "first_command": [1.0, 0.0],
        "violation": "v",
    }
    assert Trace.from_dict(old) == Trace({"kind": "orca-drive"}, "guarded", world=w, steps=24, first_command=(1.0, 0.0),
                                         obligation="PO3", violation="v")


@settings(max_examples=3, deadline=None)
@given(disturbances())
def test_disturbed_others_stay_inside_the_assumptions(dist) -> None:
    A = Assumptions()
    env = make_env(1.5, seed=1)
    dist.install(env, A)
    base = env.unwrapped
    prev = {id(v): float(v.speed) for v in base.road.vehicles if v is not base.vehicle}
    for _ in range(6):
        env.step(np.array([0.0, 0.0]))
        for v in base.road.vehicles:
            if v is base.vehicle or v.crashed:
                continue
            assert v.speed >= -1e-9  # never reversing
            dv = (float(v.speed) - prev[id(v)]) / 0.5
            assert A.accel_min_mps2 - 1e-6 <= dv <= A.accel_max_mps2 + 1e-6
            prev[id(v)] = float(v.speed)
    env.close()


def test_a_hard_braking_leader_is_applied() -> None:
    env = make_env(1.5, seed=1)
    dist = Disturbance(brake_rank=0, brake_start_step=0, brake_steps=4, brake_accel_mps2=-6.0)
    dist.install(env, Assumptions())
    base = env.unwrapped
    others = [v for v in base.road.vehicles if v is not base.vehicle]
    near = min(others, key=lambda v: float(np.linalg.norm(v.position - base.vehicle.position)))
    v0 = float(near.speed)
    env.step(np.array([0.0, 0.0]))
    assert float(near.speed) == pytest.approx(max(v0 - 3.0, 0.0), abs=1e-6)
    env.close()


def test_replay_cli_runs_a_trace_and_rejects_garbage(tmp_path) -> None:
    spec = Trace({"kind": "constant", "accel": 0.5, "steering": 0.0}, density=1.0, seed=2, steps=3)
    f = tmp_path / "trace.json"
    f.write_text(spec.to_json())
    r = subprocess.run([sys.executable, "-m", "simplex_drive.cli", "replay", str(f)], capture_output=True, text=True)
    assert r.returncode == 0, r.stdout + r.stderr
    assert "ok: 3 steps" in r.stdout
    bad = subprocess.run(
        [sys.executable, "-m", "simplex_drive.cli", "replay", "{not json"], capture_output=True, text=True
    )
    assert bad.returncode == 2 and "expected JSON" in bad.stderr
    res = run_trace(Trace.from_json(json.dumps(json.loads(spec.to_json()))))
    assert res.ok and len(res.modes) == 3


def test_an_unimportable_controller_is_a_typed_error() -> None:
    with pytest.raises(InvalidInputError, match="cannot import 'no_such_module:X'"):
        controller_from_spec({"kind": "import", "path": "no_such_module:X"})


@settings(max_examples=10, deadline=None)
@given(traffic_scenarios(max_vehicles=10))
def test_traffic_scenarios_are_consistent_with_their_layout(sc) -> None:
    w = sc.world
    for v in (w.ego, *w.others):
        assert 0 <= v.lane < sc.lanes and abs(v.y_m - 4.0 * v.lane) < 1e-9
    for i, a in enumerate((w.ego, *w.others)):
        for b in (w.ego, *w.others)[i + 1:]:
            assert a.lane != b.lane or abs(a.x_m - b.x_m) >= 8.0 - 1e-9  # no overlap at t = 0
    env = sc.make_env()
    assert env.unwrapped.config["lanes_count"] == sc.lanes and len(env.unwrapped.road.vehicles) == 1 + len(w.others)
    env.close()


def test_traffic_scenarios_validate() -> None:
    from rta.testing import traffic_scenarios as ts

    with pytest.raises(InvalidInputError, match="traffic_scenarios"):
        ts(density=(2.0, 1.0)).example()


def test_a_trace_from_a_drawn_world_round_trips_and_runs() -> None:
    world = WorldState(VehicleState(200.0, 4.0, 0.0, 15.0, lane=1), (VehicleState(260.0, 4.0, 0.0, 15.0, lane=1),))
    spec = Trace(
        {"kind": "constant", "name": "c", "accel": 0.5, "steering": 0.0}, steps=3, world=world.to_dict(), lanes=2
    )
    assert Trace.from_json(spec.to_json()) == spec
    res = run_trace(spec)
    assert res.ok and len(res.modes) == 3


def test_a_controller_alone_is_traced_and_replayed(tmp_path) -> None:
    """role "alone": the controller drives alone (no monitor, no BC); full throttle steering
    toward the road's edge leaves phi_safe (the run stops there, one violation), and the trace
    replays from its JSON."""
    import subprocess
    import sys

    from rta.testing import Trace, run_trace

    spec = Trace({"kind": "constant", "name": "full", "accel": 5.0, "steering": 0.2}, "alone", 2.0, 5, steps=40)
    res = run_trace(spec)
    assert set(res.modes) == {"alone"} and not res.ok and len(res.violations) == 1 and res.steps < 40, res.violations
    assert "off-road" in res.why or "road" in res.why, res.why
    back = Trace.from_json(spec.to_json())
    assert back == spec and '"role":"alone"' in spec.to_json()
    f = tmp_path / "alone.json"
    f.write_text(spec.to_json())
    cli = subprocess.run(
        [sys.executable, "-m", "simplex_drive.cli", "replay", str(f), "--gif", str(tmp_path / "alone.gif")],
        capture_output=True,
        text=True,
    )
    assert cli.returncode == 1 and "alone" in cli.stdout and "VIOLATION" in cli.stdout, cli.stdout[-600:]
    assert (tmp_path / "alone.gif").stat().st_size > 1000  # replay --gif draws it


def test_replay_draws_a_monitored_trace_to_a_gif(tmp_path) -> None:
    from PIL import Image

    from rta.testing import Trace, run_trace

    spec = Trace(
        {"kind": "constant", "name": "c", "accel": 0.5, "steering": 0.0},
        density=1.5,
        seed=2,
        horizon_periods=1,
        steps=3,
    )
    res = run_trace(spec, gif=tmp_path / "t.gif")
    im = Image.open(tmp_path / "t.gif")
    assert res.ok and im.n_frames == 3 and im.size[0] == 900


def test_traffic_scenarios_shrink_to_the_vehicles_that_matter() -> None:
    """The minimal drawn road with a vehicle within 30 m ahead of the ego in its lane holds
    that vehicle alone: every other vehicle is shrunk away, and it sits next to the ego."""
    from hypothesis import find, settings

    from rta.testing import traffic_scenarios

    def close_ahead(sc) -> bool:
        e = sc.world.ego
        return any(o.lane == e.lane and 0.0 < o.x_m - e.x_m < 30.0 for o in sc.world.others)

    minimal = find(traffic_scenarios(max_vehicles=10), close_ahead, settings=settings(max_examples=400, database=None))
    assert len(minimal.world.others) == 1 and minimal.lanes == 2, minimal
