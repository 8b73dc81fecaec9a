"""Theorem 1's invariant over random traces in highway-env, with ORCA-Drive as BC behind the
monitor and random / constant / bang-bang / adversarial ACs, the shipped PPO and the PPO with
noise, with and without disturbances inside the assumption model, in every way the monitor
chooses a command — switching or filter mode, ``bc_filter``, the progress rule and its creep,
k = 1, 2, 4 (``rta.testing.monitor_configs``) — (hypothesis). At every decision the trace
checker (``rta.trace.check_decision``) recomputes, outside the deciding monitor, what the
decision's source relies on: the applied command recoverable (every source but the backup's),
and ``R(s, AC, kΔt) ⊆ phi_safe`` for the AC's own command.

The CI profile runs a few short traces; ``HYPOTHESIS_PROFILE=slow`` runs ``RTA_SLOW_FACTOR``
(default 20) times as many (``benchmarks/property_campaign.py`` reports them). A failing
example prints its trace and the command that replays it (``simplex-drive replay ...``).
Every checked trace is appended to ``$RTA_TRACE_LOG`` (JSON lines) when that is set.
"""

from __future__ import annotations

import json
import os
import time
from typing import Any

from hypothesis import assume, example, given, note, settings
from hypothesis import strategies as st

from rta.highway.disturbance import Disturbance
from rta.testing import (
    MONITOR_DEFAULTS,
    Trace,
    TrafficScenario,
    advanced_controller_specs,
    disturbances,
    monitor_configs,
    run_trace,
    scenario_seeds,
    traffic_scenarios,
)


def budget(ci: int) -> int:
    if os.environ.get("HYPOTHESIS_PROFILE", "ci") == "ci":
        return ci
    return ci * int(os.environ.get("RTA_SLOW_FACTOR", "20"))


def check(spec: Trace) -> Any:
    note(f"trace: {spec.to_json()}")
    note(f"replay: {spec.replay_command()}")
    t0 = time.perf_counter()
    res = run_trace(spec)
    log = os.environ.get("RTA_TRACE_LOG")
    if log:
        with open(log, "a") as f:
            f.write(json.dumps({"spec": json.loads(spec.to_json()), "decisions": len(res.modes), "ok": res.ok,
                                "bc": res.modes.count("BC"), "seconds": round(time.perf_counter() - t0, 3)}) + "\n")
    assert res.ok, "; ".join(res.violations) + f"\nreplay with: {spec.replay_command()}"
    return res


# Explicit examples run in every profile before the drawn ones (the derandomized CI profile's
# few draws alone reach neither the PPO at k >= 2, nor ORCA-Drive as the AC, nor a disturbance
# or drawn traffic that does anything): the PPO at k = 1 (it drives) and k = 2 (its bound is
# vacuous at these widths, so the BC drives: the k-period path), ORCA-Drive as the AC, a braking
# leader with measurement error, and a drawn road with traffic around the ego.
_BRAKING = Disturbance(
    position_error_m=0.1,
    heading_error_rad=0.005,
    speed_error_mps=0.1,
    brake_rank=0,
    brake_start_step=2,
    brake_steps=6,
    brake_accel_mps2=-6.0,
    jitter_mps2=0.5,
    seed=1,
)


@settings(max_examples=budget(3), deadline=None)
@given(
    scenario_seeds(),
    advanced_controller_specs(include=("constant", "random", "bang-bang", "adversarial", "orca-drive")),
    st.sampled_from([4, 1]),
)
@example((1.5, 3), {"kind": "orca-drive"}, 1)
@example((1.0, 7), {"kind": "bang-bang", "first": [5.0, 0.1], "second": [-5.0, -0.1], "every": 2}, 4)
def test_invariant_holds_at_every_decision(scenario, ac, k) -> None:
    density, seed = scenario
    check(Trace(ac, density=density, seed=seed, horizon_periods=k, steps=16))


@settings(max_examples=budget(2), deadline=None)
@given(scenario_seeds(), advanced_controller_specs(include=("ppo", "ppo-noise")), st.sampled_from([1, 4]))
@example((1.0, 7), {"kind": "ppo"}, 1)
@example((1.5, 11), {"kind": "ppo"}, 2)
def test_invariant_with_the_ppo_and_the_noisy_ppo(scenario, ac, k) -> None:
    density, seed = scenario
    res = check(Trace(ac, density=density, seed=seed, horizon_periods=k, steps=16))
    if (scenario, ac, k) == ((1.0, 7), {"kind": "ppo"}, 1):  # the explicit example: the PPO does drive
        assert "AC" in res.modes and "BC" in res.modes, res.modes


@settings(max_examples=budget(2), deadline=None)
@given(
    scenario_seeds(),
    advanced_controller_specs(include=("constant", "bang-bang", "adversarial", "ppo-noise")),
    disturbances(),
)
@example((2.0, 5), {"kind": "toward-nearest"}, _BRAKING)
def test_no_ego_caused_collision_under_disturbances(scenario, ac, dist) -> None:
    density, seed = scenario
    res = check(Trace(ac, density=density, seed=seed, disturbance=dist, horizon_periods=1, steps=16))
    if dist is _BRAKING:  # the explicit example: the adversarial AC is overridden
        assert "BC" in res.modes, res.modes


def _drawn_road() -> TrafficScenario:
    from rta.world import VehicleState, WorldState

    ego = VehicleState(200.0, 4.0, 0.0, 18.0, lane=1)
    others = (VehicleState(235.0, 4.0, 0.0, 12.0, lane=1), VehicleState(170.0, 4.0, 0.0, 20.0, lane=1),
              VehicleState(205.0, 0.0, 0.0, 15.0, lane=0), VehicleState(190.0, 8.0, 0.0, 19.0, lane=2),
              VehicleState(250.0, 8.0, 0.0, 14.0, lane=2))
    return TrafficScenario(3, 1.5, WorldState(ego, others))


@settings(max_examples=budget(2), deadline=None)
@given(traffic_scenarios(max_vehicles=8), advanced_controller_specs(include=("constant", "bang-bang", "adversarial")))
@example(_drawn_road(), {"kind": "constant", "name": "constant", "accel": 5.0, "steering": 0.0})
def test_invariant_on_drawn_traffic_scenarios(scenario, ac) -> None:
    from rta.spec import SafetySpec

    assume(SafetySpec(lanes=scenario.lanes).initial_state_ok(scenario.world).ok)  # condition (1)
    check(Trace(ac, density=scenario.density, horizon_periods=1, steps=12, world=scenario.world.to_dict(),
                lanes=scenario.lanes))


# Every way the monitor chooses a command (docs/monitor.md), each reached by an explicit example
# and asserted to be (its sources counted in the run): the filter's lowered AC commands
# (``ac-filtered``), ORCA-Drive's filtered command (``bc_filter``: ``orca-filtered``), and filter
# mode's k-period AC check at k = 2 (the AC kept and filtered) and k = 4 (the AC kept); the creep
# behind a blocked lane is the next test's. The drawn examples draw every configuration.
_FULL = {"kind": "constant", "name": "constant", "accel": 5.0, "steering": 0.0}
_BANG2 = {"kind": "bang-bang", "first": [5.0, 0.1], "second": [-5.0, -0.1], "every": 2}
_BANG4 = {"kind": "bang-bang", "first": [5.0, 0.0], "second": [-5.0, 0.0], "every": 4}
_FILTER_K1 = {**MONITOR_DEFAULTS, "intervention": "filter", "horizon_periods": 1}
_BC_FILTER = {**MONITOR_DEFAULTS, "bc_filter": True, "horizon_periods": 1}
_FILTER_K2 = {**MONITOR_DEFAULTS, "intervention": "filter", "horizon_periods": 2}
_FILTER_K4 = {**MONITOR_DEFAULTS, "intervention": "filter", "horizon_periods": 4}
_REACHES = ((_FILTER_K1, ("ac-filtered",)), (_BC_FILTER, ("orca-filtered",)), (_FILTER_K2, ("ac", "ac-filtered")),
            (_FILTER_K4, ("ac",)))


@settings(max_examples=budget(2), deadline=None)
@given(scenario_seeds(), advanced_controller_specs(include=("constant", "random", "bang-bang", "adversarial")),
       monitor_configs())
@example((2.0, 5), _FULL, _FILTER_K1)
@example((2.0, 5), {"kind": "toward-nearest"}, _BC_FILTER)
@example((1.0, 7), _BANG2, _FILTER_K2)
@example((1.0, 7), _BANG4, _FILTER_K4)
def test_invariant_in_every_monitor_configuration(scenario, ac, config) -> None:
    density, seed = scenario
    res = check(Trace(ac, density=density, seed=seed, steps=10, **config))
    for cfg, sources in _REACHES:
        if config is cfg:  # an explicit example: it reaches the way it is there for
            for src in sources:
                assert res.sources.count(src) > 0, (src, res.sources)


@settings(max_examples=budget(1), deadline=None)
@given(st.sampled_from([2, 13, 18]), st.sampled_from(["switch", "filter"]), st.booleans())
@example(13, "filter", True)
def test_invariant_behind_a_blocked_lane_with_the_progress_rule(seed, intervention, bc_filter) -> None:
    """The blocked-lane scenario's start (crashed cars 70 m ahead in the ego's lane) with the
    shield-trained PPO: the progress rule's creep and ORCA-Drive drive it out, in either
    intervention, with or without ``bc_filter``; Theorem 1's properties hold at every decision
    (the rule replaces commands only by recoverable ones: every creep recomputed recoverable)."""
    from rta.highway import make_env
    from rta.highway.adapter import world_from_env
    from rta.learning.controller import SHIELD_WEIGHTS

    env = make_env(1.5, seed=seed, blocked_lane=True)
    world = world_from_env(env)
    env.close()
    ac = {"kind": "ppo", "weights": str(SHIELD_WEIGHTS)}
    res = check(Trace(ac, world=world.to_dict(), horizon_periods=1, steps=40, intervention=intervention,
                      bc_filter=bc_filter))
    assert res.sources.count("creep") > 0, res.sources
