"""The trace format carries the monitor's whole configuration (rta.trace.MONITOR_FIELDS): its
round trip, the earlier files that lack it (today's defaults), its validation, the plant it
builds, the strategy that draws it, the plugin's fixture that takes it, and the per-decision
checker (rta.trace.check_decision) that recomputes what each source relies on."""

from __future__ import annotations

import json
import subprocess
import sys
from dataclasses import replace

import pytest
from hypothesis import given, settings

from reach.errors import InvalidInputError
from rta.mode_manager import Mode
from rta.testing import MONITOR_DEFAULTS, MONITOR_FIELDS, Trace, check_decision, monitor_configs, run_trace
from rta.world import VehicleState, WorldSet, WorldState

_CONST = {"kind": "constant", "name": "c", "accel": 0.5, "steering": 0.0}
_FILTER = {"intervention": "filter", "bc_filter": True, "progress_periods": None, "creep_accel_mps2": 0.5,
           "block_lookahead_m": 30.0, "stall_speed_mps": 8.0, "resume_speed_mps": 11.0, "filter_iterations": 3,
           "horizon_periods": 2, "period_s": 1.0, "substeps": 10}


def test_the_whole_configuration_round_trips() -> None:
    tr = Trace(_CONST, density=2.0, seed=3, steps=5, **_FILTER)
    d = json.loads(tr.to_json())
    assert {k: d[k] for k in MONITOR_FIELDS} == _FILTER  # written explicitly: the file replays as it was run
    assert Trace.from_json(tr.to_json()) == tr
    assert tr.monitor_kwargs() == _FILTER
    text = tr.describe()
    assert "filter + bc_filter, no progress rule" in text and "plant period 1 s in 10 sub-steps" in text
    default = Trace(_CONST)
    assert default.monitor_kwargs() == MONITOR_DEFAULTS and Trace.from_json(default.to_json()) == default


def test_an_old_trace_file_without_the_configuration_loads_with_todays_defaults() -> None:
    """A ``kind: trace`` file written before the configuration was carried (horizon only)."""
    old = {"kind": "trace", "role": "ac", "controller": {"kind": "toward-nearest"}, "density": 2.0, "seed": 5,
           "disturbance": {"brake_rank": 1}, "horizon_periods": 1, "steps": 4}
    tr = Trace.from_dict(old)
    assert tr.monitor_kwargs() == {**MONITOR_DEFAULTS, "horizon_periods": 1}
    assert (tr.intervention, tr.bc_filter, tr.progress_periods, tr.creep_accel_mps2, tr.block_lookahead_m,
            tr.stall_speed_mps, tr.resume_speed_mps, tr.period_s, tr.substeps) == \
        ("switch", False, 2, 1.0, 60.0, 10.0, 12.0, 0.5, 5)
    # no horizon either: k = 4, as before
    assert Trace.from_dict({k: v for k, v in old.items() if k != "horizon_periods"}).horizon_periods == 4
    # the monitor it builds is the monitor's own default (the file replays as it ran)
    from rta.monitor import RuntimeMonitor

    mon = RuntimeMonitor(None, None, **tr.monitor_kwargs())
    dflt = RuntimeMonitor(None, None, horizon_periods=1)
    assert all(getattr(mon, k) == getattr(dflt, k) for k in MONITOR_FIELDS if k != "horizon_periods")


@pytest.mark.parametrize(
    ("field", "value", "match"),
    [
        ("intervention", "nudge", "intervention one of"),
        ("bc_filter", 1, "bc_filter a bool"),
        ("progress_periods", 0, "progress_periods an int >= 1 or None"),
        ("creep_accel_mps2", -1.0, "creep_accel_mps2 a finite number >= 0"),
        ("creep_accel_mps2", 6.0, r"creep_accel_mps2 in \[0, 5\]"),
        ("block_lookahead_m", float("inf"), "block_lookahead_m a finite number"),
        ("stall_speed_mps", 13.0, "stall_speed_mps < resume_speed_mps"),
        ("filter_iterations", -1, "filter_iterations an int >= 0"),
        ("period_s", 0.0, "period_s a finite number > 0"),
        ("substeps", 0, "substeps an int >= 1"),
    ],
)
def test_a_bad_configuration_is_a_typed_error(field, value, match) -> None:
    with pytest.raises(InvalidInputError, match=match):
        Trace(_CONST, **{field: value})


@pytest.mark.parametrize(
    ("key", "value", "match"),
    [
        ("intervention", "nudge", "intervention must be one of"),
        ("progress_periods", 0, "progress_periods must be >= 1"),
        ("period_s", 0, "period_s must be > 0"),
        ("bc_filter", "yes", "bc_filter must be boolean"),
        ("filter_steps", 3, "unknown key 'filter_steps'"),
    ],
)
def test_the_schema_rejects_a_bad_configuration(key, value, match) -> None:
    d = json.loads(Trace(_CONST).to_json())
    d[key] = value
    with pytest.raises(InvalidInputError, match=match):
        Trace.from_dict(d)
    d[key] = None if key == "progress_periods" else d.get(key)
    if key == "progress_periods":
        assert Trace.from_dict(d).progress_periods is None  # null: the rule off


def test_a_trace_runs_on_its_own_plant() -> None:
    """period_s / substeps build highway-env's plant (1 Hz, 10 sub-steps here) and the monitor's."""
    world = WorldState(VehicleState(200.0, 4.0, 0.0, 15.0, lane=1), (VehicleState(290.0, 4.0, 0.0, 15.0, lane=1),))
    tr = Trace(_CONST, world=world.to_dict(), steps=3, horizon_periods=1, period_s=1.0, substeps=10)
    assert tr.plant_overrides() == {"policy_frequency": 1.0, "simulation_frequency": 10.0}
    res = run_trace(tr)
    assert res.ok and res.steps == 3, res.violations
    # the ego advanced about 15 m per (1 s) period, not 7.5 m (a 0.5 s plant)
    from rta.highway import env_from_world

    env = env_from_world(world, **tr.plant_overrides())
    assert env.unwrapped.config["policy_frequency"] == 1.0 and env.unwrapped.config["simulation_frequency"] == 10.0
    env.close()
    assert Trace(_CONST).plant_overrides() == {}


def test_replay_cli_prints_the_trace_period(tmp_path) -> None:
    world = WorldState(VehicleState(200.0, 4.0, 0.0, 15.0, lane=1), ())
    f = tmp_path / "t.json"
    f.write_text(Trace(_CONST, world=world.to_dict(), steps=2, horizon_periods=1, intervention="filter",
                       period_s=1.0, substeps=10).to_json())
    r = subprocess.run([sys.executable, "-m", "simplex_drive.cli", "replay", str(f)], capture_output=True, text=True)
    assert r.returncode == 0, r.stdout + r.stderr
    assert "t=  1.0s" in r.stdout and "filter" in r.stdout and "ok: 2 steps" in r.stdout


@settings(max_examples=15, deadline=None)
@given(monitor_configs(plants=((0.5, 5), (1.0, 15))))
def test_drawn_configurations_are_traces(cfg) -> None:
    assert tuple(cfg) == MONITOR_FIELDS
    tr = Trace(_CONST, **cfg)
    assert tr.monitor_kwargs() == cfg and Trace.from_json(tr.to_json()) == tr


@settings(max_examples=5, deadline=None)
@given(monitor_configs(interventions=("filter",), bc_filter=(True,), horizons=(2,), progress_periods=(None,)))
def test_a_fixed_choice_is_kept(cfg) -> None:
    assert (cfg["intervention"], cfg["bc_filter"], cfg["horizon_periods"], cfg["progress_periods"]) == \
        ("filter", True, 2, None)


@pytest.mark.filterwarnings("ignore::hypothesis.errors.NonInteractiveExampleWarning")
def test_monitor_configs_validate_up_front() -> None:
    for bad, match in (
        ({"interventions": ("nudge",)}, "intervention one of"),
        ({"interventions": "filter"}, "a tuple of choices"),
        ({"horizons": ()}, "at least one choice"),
        ({"horizons": (0,)}, "horizon_periods an int >= 1"),
        ({"plants": ((0.5,),)}, "plant pairs"),
        ({"stall_resume_mps": ((12.0, 10.0),)}, "stall_speed_mps < resume_speed_mps"),
    ):
        with pytest.raises(InvalidInputError, match=match):
            monitor_configs(**bad).example()


def test_the_shield_fixture_takes_the_configuration(simplex_shield) -> None:
    import numpy as np

    cfg = {**MONITOR_DEFAULTS, **_FILTER}
    shield = simplex_shield(density=1.0, seed=0, **cfg)
    m = shield.monitor
    assert {k: getattr(m, "k" if k == "horizon_periods" else k) for k in MONITOR_FIELDS} == cfg
    assert (shield.period_s, shield.substeps) == (1.0, 10)
    _, _, _, _, info = shield.step(np.array([1.0, 0.0]))
    assert info["rta"]["source"] in ("ac", "ac-filtered", "orca-drive", "orca-filtered", "backup")
    plain = simplex_shield(density=1.0, seed=0)
    assert (plain.monitor.intervention, plain.monitor.bc_filter, plain.monitor.k) == ("switch", False, 1)
    with pytest.raises(InvalidInputError, match="intervention"):
        simplex_shield(intervention="nudge")


# ---------------------------------------------------------------- the per-decision checker
def _setup(**cfg):
    """A trace, its checker monitor and fresh AC, and one real decision on a road with a standing
    vehicle 25 m ahead of the ego (15 m/s) in its lane: full throttle is not recoverable there."""
    from reach import BicycleParams
    from rta.controllers import OrcaDrive
    from rta.monitor import RuntimeMonitor
    from rta.registry import controller_from_spec
    from rta.spec import SafetySpec

    tr = Trace(_CONST, **cfg)
    world = WorldState(VehicleState(200.0, 4.0, 0.0, 15.0, lane=1), (VehicleState(230.0, 4.0, 0.0, 0.0, lane=1),))

    def monitor():
        return RuntimeMonitor(controller_from_spec(tr.controller), OrcaDrive(), spec=SafetySpec(),
                              **tr.monitor_kwargs())

    d = monitor().decide(world)
    checker = monitor()
    params = BicycleParams.table2(min_speed_mps=0.0, max_speed_mps=20.0)
    return tr, checker, checker.advanced, d, WorldSet.around(world), params


def test_the_checker_accepts_the_monitors_own_decisions() -> None:
    for cfg in ({}, {"intervention": "filter", "horizon_periods": 1}, {"bc_filter": True, "horizon_periods": 2}):
        tr, checker, ac, d, ws, params = _setup(**cfg)
        assert check_decision(tr, checker, ac, d, ws, params) == [], (cfg, d.source, d.reason)


def test_the_checker_finds_an_unrecoverable_applied_command() -> None:
    tr, checker, ac, d, ws, params = _setup(intervention="filter", bc_filter=True)
    assert not checker.recoverable(replace(ws, prior=d.prior), (5.0, 0.0))[0]
    for src, mode in (("orca-drive", Mode.BC), ("orca-filtered", Mode.BC), ("creep", Mode.BC),
                      ("ac-filtered", Mode.AC)):
        bad = replace(d, source=src, mode=mode, command=(5.0, 0.0), ac_proposal=(5.0, 0.0))
        found = check_decision(tr, checker, ac, bad, ws, params)
        assert len(found) == 1 and f"{src}'s command (5.000, 0.0000) applied but not recoverable" in found[0], found
    # the backup's command is not rechecked (its certificate is the previous decision's)
    assert check_decision(tr, checker, ac, replace(d, source="backup", mode=Mode.BC, command=(5.0, 0.0)), ws,
                          params) == []


def test_the_checker_finds_what_the_configuration_cannot_produce() -> None:
    tr, checker, ac, d, ws, params = _setup(progress_periods=None)
    cmd = checker.backup.command(d.world)
    found = check_decision(tr, checker, ac, replace(d, source="ac-filtered", mode=Mode.AC, command=cmd,
                                                    ac_proposal=(5.0, cmd[1])), ws, params)
    assert any("source 'ac-filtered' from a monitor with intervention 'switch'" in f for f in found), found
    found = check_decision(tr, checker, ac, replace(d, source="creep", mode=Mode.BC, command=cmd), ws, params)
    assert any("source 'creep'" in f for f in found), found
    found = check_decision(tr, checker, ac, replace(d, source="orca-drive", mode=Mode.AC, command=cmd), ws, params)
    assert any("mode AC with source 'orca-drive'" in f for f in found), found


def test_the_checker_finds_a_filtered_command_that_is_not_the_proposals() -> None:
    tr, checker, ac, d, ws, params = _setup(intervention="filter", horizon_periods=1)
    cmd = checker.backup.command(d.world)  # recoverable: only the filter's own rule is broken
    for proposal in ((cmd[0] - 1.0, cmd[1]), (5.0, cmd[1] + 0.1)):
        found = check_decision(tr, checker, ac, replace(d, source="ac-filtered", mode=Mode.AC, command=cmd,
                                                        ac_proposal=proposal), ws, params)
        assert len(found) == 1 and "is not the proposal" in found[0], found


def test_the_checker_finds_an_ac_command_kept_against_its_check() -> None:
    tr, checker, ac, d, ws, params = _setup(intervention="filter", horizon_periods=1)
    bad = replace(d, source="ac", mode=Mode.AC, command=(5.0, 0.0),
                  verdicts=replace(d.verdicts, ac_reach_safe=False))
    found = check_decision(tr, checker, ac, bad, ws, params)
    assert any("applied although the AC check failed" in f for f in found), found
    assert any("not recoverable" in f for f in found), found
